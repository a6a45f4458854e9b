//! `windcap loop`: a seamless cycle cut out of the captured clip.
//!
//! The cycle runs from source frame `i` for `length` frames, to just before frame `j = i +
//! length`. The pair `(i, j)` is the one whose poses and velocities are closest, among cycle
//! lengths within a tolerance of the asked one: per branch joint, the angle between its local
//! rotations at `i` and `j` and the angle between its frame-to-frame rotations there (scaled
//! by half the blend, the pose error a velocity mismatch builds up over it), each weighted by
//! the branch's length. The cycle's last `blend` frames are then cross-faded, rotation by
//! rotation (slerp, with a smoothstep weight rising from 0 to 1), from source frames `j -
//! blend ..` into `i - blend ..`, the frames that lead into `i` in the footage: the cycle's last
//! frame is source frame `i - 1`, so it runs into its first, `i`, exactly as the footage does.

use crate::author::{Poses, blend_pose, joint_positions, largest_displacement};
use crate::error::{Error, Result};
use crate::model::Cycle;
use crate::model::Skeleton;

/// The choices of `windcap loop`.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopOptions {
    /// The asked cycle length, frames.
    pub length: usize,
    /// How far the cycle length may stray from `length`, frames.
    pub tolerance: usize,
    /// Frames cross-faded at the end of the cycle.
    pub blend: usize,
    /// How many times the USD file repeats the cycle.
    pub repeats: usize,
}

impl LoopOptions {
    /// A cycle of about `length` frames: it may stray by a tenth of that, with the default
    /// blend and repeats.
    pub fn for_length(length: usize) -> Self {
        Self { length, tolerance: length / 10, ..Self::default() }
    }
}

impl Default for LoopOptions {
    fn default() -> Self {
        Self { length: 120, tolerance: 12, blend: 12, repeats: 2 }
    }
}

/// What `windcap loop` found.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReport {
    pub cycle: Cycle,
    pub length: usize,
    /// The largest frame-to-frame joint displacement inside the source clip, scene units.
    pub largest_step: f64,
    /// The largest departure from steady motion (as `residual_jump`) inside the source clip.
    pub largest_residual: f64,
    /// The plant's height: the highest joint above the base over the clip, scene units.
    pub height: f64,
}

/// The loop's matching cost of the source frames `i` and `j` (see the module's doc).
fn seam_cost(poses: &Poses, lengths: &[f64], i: usize, j: usize, blend: usize) -> f64 {
    let velocity_weight = (0.5 * blend.max(1) as f64).powi(2);
    let mut cost = 0.0;
    for (k, &length) in lengths.iter().enumerate() {
        if length == 0.0 {
            continue;
        }
        let pose = poses[i][k].rotation.angle_to(&poses[j][k].rotation);
        let vi = poses[i][k].rotation * poses[i - 1][k].rotation.inverse();
        let vj = poses[j][k].rotation * poses[j - 1][k].rotation.inverse();
        cost += length * (pose * pose + velocity_weight * vi.angle_to(&vj).powi(2));
    }
    cost
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The cycle of `poses` from source frame `i` for `length` frames, its end cross-faded over
/// `blend` frames into the frames before `i`.
pub fn cross_fade(poses: &Poses, i: usize, length: usize, blend: usize) -> Poses {
    let j = i + length;
    (0..length)
        .map(|k| match (k + blend).checked_sub(length) {
            None => poses[i + k].clone(),
            Some(m) => {
                let w = if blend == 1 { 1.0 } else { smoothstep(m as f64 / (blend - 1) as f64) };
                blend_pose(&poses[j - blend + m], &poses[i - blend + m], w)
            }
        })
        .collect()
}

/// The largest distance of a joint at `next` from where the two poses before it point.
fn residual(
    before: &[nalgebra::Vector3<f64>],
    last: &[nalgebra::Vector3<f64>],
    next: &[nalgebra::Vector3<f64>],
) -> f64 {
    before.iter().zip(last).zip(next).map(|((a, b), c)| (c - (2.0 * b - a)).norm()).fold(0.0, f64::max)
}

/// Makes `file` (every level of detail) a seamless loop of about `o.length` frames.
pub fn make_loop(file: &mut Skeleton, o: &LoopOptions) -> Result<LoopReport> {
    if file.cycle.is_some() {
        return Err(Error::invalid("loop", "the skeleton is already a loop; give the clip's own skeleton"));
    }
    let frames = file.frames();
    let blend = o.blend;
    let shortest = o.length.saturating_sub(o.tolerance).max(blend.max(2));
    // Frames before the start feed the blend (and one more the velocity).
    let first = blend.max(1);
    if o.length < 2 || o.repeats == 0 || first + shortest >= frames {
        return Err(Error::option(
            "length",
            format!(
                "a loop of {} frames (tolerance {}) with a blend of {blend} needs more than {} frames; the clip has {frames}",
                o.length,
                o.tolerance,
                first + shortest
            ),
        ));
    }
    let poses = file.local.clone();
    let lengths: Vec<f64> = file.joints.iter().map(|j| j.length).collect();
    let mut best: Option<(f64, usize, usize)> = None;
    for length in shortest..=o.length + o.tolerance {
        for i in first..frames.saturating_sub(length) {
            let cost = seam_cost(&poses, &lengths, i, i + length, blend);
            // Ties go to the length nearest the asked one, then the earliest start.
            let key = |c: f64, l: usize| (c, l.abs_diff(o.length));
            if best.is_none_or(|(c, l, _)| key(cost, length) < key(c, l)) {
                best = Some((cost, length, i));
            }
        }
    }
    let (_, length, i) = best.expect("the frame checks leave at least one pair");
    let parents = file.parents();
    let positions: Vec<Vec<nalgebra::Vector3<f64>>> = poses.iter().map(|p| joint_positions(&parents, p)).collect();
    let faded = cross_fade(&poses, i, length, blend);
    let cycle_positions: Vec<Vec<nalgebra::Vector3<f64>>> =
        faded.iter().map(|p| joint_positions(&parents, p)).collect();
    let steps = positions.windows(2).map(|w| largest_displacement(&w[0], &w[1]));
    let residuals = positions.windows(3).map(|w| residual(&w[0], &w[1], &w[2]));
    let n = cycle_positions.len();
    let cycle = Cycle {
        repeats: o.repeats,
        source_first_frame: i,
        blend_frames: blend,
        cut_jump: largest_displacement(&positions[i], &positions[i + length]),
        residual_jump: residual(&cycle_positions[n - 2], &cycle_positions[n - 1], &cycle_positions[0]),
    };
    let report = LoopReport {
        cycle: cycle.clone(),
        length,
        largest_step: steps.fold(0.0, f64::max),
        largest_residual: residuals.fold(0.0, f64::max),
        height: positions.iter().flatten().map(|p| p.y).fold(0.0, f64::max),
    };
    file.set_local_poses(faded);
    file.cycle = Some(cycle.clone());
    for v in &mut file.levels_of_detail {
        let poses = cross_fade(&v.local, i, length, blend);
        v.set_local_poses(poses);
        v.cycle = Some(cycle.clone());
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::skeleton::tests::swinging_file;

    #[test]
    fn a_periodic_swing_loops_at_its_period_with_no_jump() {
        // Period 37 frames, asked 40 give or take 4: the seam is found at the period itself.
        let mut file = swinging_file(120, |t| 0.3 * (std::f64::consts::TAU * t / 37.0).sin());
        let o = LoopOptions { length: 40, tolerance: 4, blend: 6, repeats: 3 };
        let r = make_loop(&mut file, &o).unwrap();
        assert_eq!(r.length, 37);
        assert_eq!(file.frames(), 37);
        assert!(r.cycle.cut_jump < 1e-9, "{}", r.cycle.cut_jump);
        // The seam bends no more than the swing itself does.
        assert!(r.cycle.residual_jump <= r.largest_residual * (1.0 + 1e-9), "{r:?}");
        assert_eq!(file.cycle.as_ref().unwrap().repeats, 3);
        // The cycle's last frame is the source frame before its first.
        let i = r.cycle.source_first_frame;
        let source = swinging_file(120, |t| 0.3 * (std::f64::consts::TAU * t / 37.0).sin());
        let last = file.local[36][0];
        assert!(last.rotation.angle_to(&source.local[i - 1][0].rotation) < 1e-12);
        // A loop is not looped again; a clip too short is refused with what it needs.
        assert!(make_loop(&mut file, &o).unwrap_err().to_string().contains("already a loop"));
        let mut short = swinging_file(30, |t| t);
        let e = make_loop(&mut short, &o).unwrap_err().to_string();
        assert!(e.contains("the clip has 30"), "{e}");
    }

    #[test]
    fn the_cross_fade_runs_from_the_cycle_into_the_frames_before_its_start() {
        // A drifting motion has no seam of its own: the blend must make one.
        let source = swinging_file(60, |t| 0.01 * t);
        let poses = source.local.clone();
        let faded = cross_fade(&poses, 10, 30, 8);
        // Untouched before the blend; the blend's first frame is still the source's own.
        for k in 0..23 {
            assert_eq!(faded[k][0].rotation, poses[10 + k][0].rotation);
        }
        // Its last frame is source frame 9, which leads into frame 10, the cycle's first.
        assert!(faded[29][0].rotation.angle_to(&poses[9][0].rotation) < 1e-12);
        // The seam steps as the footage does; inside the blend a step grows by at most the
        // smoothstep's steepest slope (1.5 / (blend - 1)) times the gap being closed.
        let step = poses[1][0].rotation.angle_to(&poses[0][0].rotation);
        let seam = faded[29][0].rotation.angle_to(&faded[0][0].rotation);
        assert!((seam - step).abs() < 1e-12);
        let gap = poses[32][0].rotation.angle_to(&poses[2][0].rotation);
        for k in 0..29 {
            let next = &faded[k + 1][0].rotation;
            assert!(faded[k][0].rotation.angle_to(next) <= step + 1.5 * gap / 7.0 + 1e-12, "frame {k}");
        }
    }
}
