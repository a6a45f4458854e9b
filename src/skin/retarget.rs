//! Hierarchical retargeting: the captured skeleton's motion put onto the target plant's own
//! branches ([`crate::plant::PlantGraph`]), as production plant rigs move a plant:
//! each branch turns about its own pivot on its parent, children inherit their parents' motion,
//! so nothing tears and nothing stretches.
//!
//! [`match_branches`] chooses each target branch's captured joint by order in the hierarchy,
//! direction and position within the placed capture, preferring a child of the joint that
//! drives its parent. The best target branch of each captured joint takes its motion as it is;
//! every other branch driven by the same joint takes it with a phase of its own and an
//! amplitude scaled by its length and thickness against that best branch's, so neighbours do
//! not move in lockstep. [`retarget`] builds the skeleton: a still root at the trunk's foot (the
//! anchor), a joint at every branch's pivot whose rotation curve is its captured joint's
//! rotation relative to that joint's parent, fixed lengths, a tip at every branch end that
//! carries no branch. [`compute_structure_weights`] binds each point to its branch, blending
//! only across the joint at the branch's base; leaves are rigid on their twig.

use nalgebra::{UnitQuaternion, Vector3};

use crate::model::{Joint, JointKind, Skeleton, Transform};
use crate::plant::PlantGraph;
use crate::skin::weights::Weights;

/// Which skeleton a plant is bound to (as `bind --json` names it: `structure`, `capture`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Retarget {
    /// The plant's own branches, each driven by a captured joint (this module).
    Structure,
    /// The captured skeleton itself, placed on the mesh, points bound to its nearest bones.
    Capture,
}

/// How `bind` retargets when told nothing.
pub const DEFAULT_RETARGET: Retarget = Retarget::Structure;

/// How one target branch is driven.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// The captured joint.
    pub joint: usize,
    /// Whether the branch sways on its parent as the joint does on its own parent (no joint of
    /// the capture lies under the parent's: no good match); otherwise the branch turns in the
    /// world as the joint does.
    pub sway: bool,
    /// Whether this is the joint's best match, which moves as the joint does.
    pub exact: bool,
    /// Frames the joint's motion is shifted by.
    pub phase: f64,
    /// The share of the joint's rotation the branch turns by.
    pub amplitude: f64,
}

/// A captured branch joint at the bind pose, in the mesh's space.
struct Captured {
    joint: usize,
    order: usize,
    mid: Vector3<f64>,
    direction: Vector3<f64>,
}

fn captured_branches(s: &Skeleton) -> Vec<Captured> {
    let mut order = vec![0usize; s.joints.len()];
    for (k, j) in s.joints.iter().enumerate() {
        order[k] = j.parent.map_or(0, |p| order[p] + usize::from(s.joints[p].kind == JointKind::Branch));
    }
    crate::skin::bind::bones(s)
        .into_iter()
        .map(|b| Captured {
            joint: b.joint,
            order: order[b.joint],
            mid: 0.5 * (b.start + b.end),
            direction: (b.end - b.start) / s.joints[b.joint].length,
        })
        .collect()
}

/// Whether captured joint `a` lies under `b`.
fn under(s: &Skeleton, mut a: usize, b: usize) -> bool {
    while let Some(p) = s.joints[a].parent {
        if p == b {
            return true;
        }
        a = p;
    }
    false
}

/// A number in [0, 1) from `k`, the same on every machine (SplitMix64).
fn unit_hash(k: u64) -> f64 {
    let mut z = k.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    (z ^ (z >> 31)) as f64 / 2f64.powi(64)
}

/// Each target branch's drive from the placed captured skeleton `s` (one level of detail).
pub fn match_branches(graph: &PlantGraph, s: &Skeleton) -> Vec<Drive> {
    let captured = captured_branches(s);
    let root = captured.iter().find(|c| s.joints[c.joint].parent.is_none()).map_or(0, |c| c.joint);
    let max_order_c = captured.iter().map(|c| c.order).max().unwrap_or(0).max(1) as f64;
    // How many generations grow from each captured joint and each target branch.
    let mut below_c = vec![0usize; s.joints.len()];
    for c in captured.iter().rev() {
        if let Some(p) = s.joints[c.joint].parent {
            below_c[p] = below_c[p].max(below_c[c.joint] + 1);
        }
    }
    let mut below_t = vec![0usize; graph.branches.len()];
    for (k, b) in graph.branches.iter().enumerate().rev() {
        if let Some(p) = b.parent {
            below_t[p] = below_t[p].max(below_t[k] + 1);
        }
    }
    let max_order_t = graph.branches.iter().map(|b| b.order).max().unwrap_or(0).max(1) as f64;
    let h = graph.height;
    let mut chosen: Vec<(usize, f64)> = Vec::with_capacity(graph.branches.len());
    for (k, b) in graph.branches.iter().enumerate() {
        let Some(parent) = b.parent else {
            chosen.push((root, 0.0));
            continue;
        };
        let parent_joint = chosen[parent].0;
        let mid = 0.5 * (b.base + b.end);
        let direction = (b.end - b.base).try_normalize(1e-12).unwrap_or_else(Vector3::y);
        let has_children = captured.iter().any(|c| c.joint != root && under(s, c.joint, parent_joint));
        let score = |c: &Captured| {
            let order = (b.order as f64 / max_order_t - c.order as f64 / max_order_c).abs()
                + (below_t[k] as f64 / max_order_t - below_c[c.joint] as f64 / max_order_c).abs();
            let turn = 0.5 * (1.0 - direction.dot(&c.direction));
            let apart = (mid - c.mid).norm() / h;
            let lineage = if has_children && !under(s, c.joint, parent_joint) { 0.5 } else { 0.0 };
            order + turn + apart + lineage
        };
        let best = captured
            .iter()
            .filter(|c| c.joint != root || captured.len() == 1)
            .map(|c| (c.joint, score(c)))
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .unwrap_or((root, 0.0));
        chosen.push(best);
    }
    // Each captured joint's best branch moves as it does; the others take its motion late or
    // early, scaled.
    let mut best_of = std::collections::HashMap::new();
    for (k, &(joint, score)) in chosen.iter().enumerate() {
        let e = best_of.entry(joint).or_insert(k);
        if score < chosen[*e].1 {
            *e = k;
        }
    }
    // Phases within a quarter of a second either way (and a tenth of the clip): enough that
    // neighbours do not move in lockstep, little enough that a branch still sways with its
    // parent as the captured branches swayed with theirs.
    let spread = (0.1 * s.frames() as f64).min(0.25 * s.fps);
    let lengths: Vec<f64> = s.joints.iter().map(|j| j.length).collect();
    // A branch longer than its captured joint turns by less (by the square root of their
    // lengths' ratio), so that its end moves not much farther than the joint's end did.
    let reach = |k: usize, joint: usize| (lengths[joint] / graph.branches[k].length().max(1e-12)).sqrt().min(1.0);
    (0..chosen.len())
        .map(|k| {
            let joint = chosen[k].0;
            let b = &graph.branches[k];
            let Some(parent) = b.parent else {
                return Drive { joint, sway: false, exact: true, phase: 0.0, amplitude: reach(k, joint) };
            };
            let parent_joint = chosen[parent].0;
            let phase = (2.0 * unit_hash(k as u64) - 1.0) * spread;
            if !under(s, joint, parent_joint) {
                // No joint of the capture under the parent's: a captured branch's own sway,
                // late or early, the more the longer and thinner the branch against its parent.
                let q = &graph.branches[parent];
                let ratio =
                    (b.length() / lengths[joint].max(1e-12)).sqrt() * (q.thickness / b.thickness.max(1e-12)).powf(0.25);
                let amplitude = (0.3 * ratio).clamp(0.05, 0.3);
                return Drive { joint, sway: true, exact: false, phase, amplitude };
            }
            let best = best_of[&joint];
            if best == k {
                let amplitude = reach(k, joint);
                return Drive { joint, sway: false, exact: true, phase: 0.0, amplitude };
            }
            let r = &graph.branches[best];
            let ratio = (b.length() / r.length().max(1e-12)) * (r.thickness / b.thickness.max(1e-12));
            let amplitude = ratio.sqrt().clamp(0.5, 1.0) * reach(k, joint);
            Drive { joint, sway: false, exact: false, phase, amplitude }
        })
        .collect()
}

/// Captured joint `c`'s world rotation at `frame` from its bind pose.
fn world_motion(s: &Skeleton, world: &[Transform], c: usize) -> UnitQuaternion<f64> {
    world[c].rotation * s.bind_transforms[c].rotation.inverse()
}

/// Captured joint `c`'s rotation relative to its parent at `frame`, in the bind pose's world
/// axes: what it adds to its parent's motion (the parent's world motion undone, then `c`'s).
fn relative_rotation(s: &Skeleton, c: usize, frame: usize) -> UnitQuaternion<f64> {
    let bind = &s.bind_transforms;
    match s.joints[c].parent {
        None => s.local[frame][c].rotation * bind[c].rotation.inverse(),
        Some(p) => {
            let bind_local = bind[p].rotation.inverse() * bind[c].rotation;
            let q = s.local[frame][c].rotation * bind_local.inverse();
            bind[p].rotation * q * bind[p].rotation.inverse()
        }
    }
}

/// Where a shifted time falls in the animation: around a loop, back and forth in a clip.
fn shifted(s: &Skeleton, t: f64) -> f64 {
    let n = s.frames() as f64;
    if n <= 1.0 {
        return 0.0;
    }
    if s.cycle.is_some() {
        t.rem_euclid(n)
    } else {
        let period = 2.0 * (n - 1.0);
        let x = t.rem_euclid(period);
        if x > n - 1.0 { period - x } else { x }
    }
}

/// Every joint's world rotation from its bind pose, at every frame.
fn world_motions(s: &Skeleton) -> Vec<Vec<UnitQuaternion<f64>>> {
    (0..s.frames())
        .map(|f| {
            let world = s.world_transforms(f);
            (0..s.joints.len()).map(|c| world_motion(s, &world, c)).collect()
        })
        .collect()
}

/// The rotation drive `d` turns its branch by at `frame`, in the bind pose's world axes: in the
/// world (`motions`, from [`world_motions`]), or on its parent for a sway. Counted from the
/// clip's first frame, as the capture's motion is: a phased branch starts where the plant was
/// modelled too, so the first frame is the plant's own shape.
fn driven_rotation(s: &Skeleton, motions: &[Vec<UnitQuaternion<f64>>], d: &Drive, frame: usize) -> UnitQuaternion<f64> {
    let n = s.frames();
    let at = |frame: usize| match d.sway {
        false => motions[frame][d.joint],
        true => relative_rotation(s, d.joint, frame),
    };
    let turned = |frame: usize| {
        let t = shifted(s, frame as f64 + d.phase);
        let (a, f) = (t.floor() as usize, t.fract());
        let q = at(a.min(n - 1)).slerp(&at((a + 1).min(n - 1)), f);
        UnitQuaternion::identity().slerp(&q, d.amplitude)
    };
    turned(frame) * turned(0).inverse()
}

/// A rotation turning +Y onto `direction`.
fn frame_along(direction: &Vector3<f64>) -> UnitQuaternion<f64> {
    let d = direction.try_normalize(1e-12).unwrap_or_else(Vector3::y);
    crate::skeleton::animation::arc(&Vector3::y(), &d)
}

/// The joint of each branch's first segment (a branch's segments' joints follow it); joint 0 is
/// the anchor at the foot.
pub fn first_joints(graph: &PlantGraph) -> Vec<usize> {
    let mut first = Vec::with_capacity(graph.branches.len());
    let mut next = 1;
    for b in &graph.branches {
        first.push(next);
        next += b.segments();
    }
    first
}

/// The joint a branch's first segment hangs from: its parent's segment where it grows (the
/// anchor, for the trunk).
fn joint_before(graph: &PlantGraph, first: &[usize], k: usize) -> usize {
    let b = &graph.branches[k];
    b.parent.map_or(0, |p| first[p] + b.parent_segment)
}

/// The share of its branch's turn on its parent each segment turns by, from the base out: a
/// bend spread evenly along the stem (the turn growing with the distance from the pivot) that
/// turns its chord, base to end, as the branch's drive turns it.
fn bend_shares(axis: &[Vector3<f64>]) -> Vec<f64> {
    let lengths: Vec<f64> = axis.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let total: f64 = lengths.iter().sum();
    let mut arc = 0.0;
    let mids: Vec<f64> = lengths
        .iter()
        .map(|&l| {
            arc += l;
            arc - 0.5 * l
        })
        .collect();
    let moment: f64 = lengths.iter().zip(&mids).map(|(l, m)| l * m).sum();
    if moment <= 0.0 {
        return vec![1.0; lengths.len()];
    }
    mids.iter().map(|m| m * total / moment).collect()
}

/// The target plant's skeleton, animated by the captured skeleton `s` through `drives`: a
/// joint at the start of every segment of every branch's axis.
pub fn retarget(graph: &PlantGraph, s: &Skeleton, drives: &[Drive]) -> Skeleton {
    let branches = &graph.branches;
    let first = first_joints(graph);
    let foot = branches[0].base;
    let mut joints = vec![Joint::new("root".into(), None, JointKind::Branch)];
    let mut world = vec![Transform { translation: foot, rotation: UnitQuaternion::identity() }];
    let mut carries = vec![vec![false; 0]; branches.len()];
    for (k, b) in branches.iter().enumerate() {
        carries[k] = vec![false; b.segments()];
        if let Some(p) = b.parent {
            carries[p][b.parent_segment] = true;
        }
    }
    for (k, b) in branches.iter().enumerate() {
        let axis = b.axis();
        for (i, w) in axis.windows(2).enumerate() {
            let parent = if i == 0 { joint_before(graph, &first, k) } else { first[k] + i - 1 };
            let name = match i {
                0 => format!("{}/b{k}", joints[parent].name),
                _ => format!("{}/s{i}", joints[parent].name),
            };
            joints.push(Joint { length: (w[1] - w[0]).norm(), ..Joint::new(name, Some(parent), JointKind::Branch) });
            world.push(Transform { translation: w[0], rotation: frame_along(&(w[1] - w[0])) });
        }
    }
    for (k, b) in branches.iter().enumerate().filter(|(k, b)| !carries[*k][b.segments() - 1]) {
        let parent = first[k] + b.segments() - 1;
        let name = format!("{}/b{k}_tip", joints[parent].name);
        joints.push(Joint::new(name, Some(parent), JointKind::Tip));
        let length = joints[parent].length;
        world.push(world[parent].then_local(&Transform {
            translation: Vector3::new(0.0, length, 0.0),
            rotation: UnitQuaternion::identity(),
        }));
    }
    let rest: Vec<Transform> = joints
        .iter()
        .zip(&world)
        .map(|(j, w)| match j.parent {
            None => *w,
            Some(p) => Transform {
                translation: world[p].rotation.inverse() * (w.translation - world[p].translation),
                rotation: world[p].rotation.inverse() * w.rotation,
            },
        })
        .collect();
    let shares: Vec<Vec<f64>> = branches.iter().map(|b| bend_shares(&b.axis())).collect();
    let motions = world_motions(s);
    let local: Vec<Vec<Transform>> = (0..s.frames())
        .map(|f| {
            // Each joint's world rotation from its bind pose, and each branch's chord's, parents
            // first. A sway adds to its parent's chord's motion, not to the bend where it grows.
            let mut moved = vec![UnitQuaternion::identity(); joints.len()];
            let mut chords: Vec<UnitQuaternion<f64>> = Vec::with_capacity(branches.len());
            let mut pose = rest.clone();
            for (k, d) in drives.iter().enumerate() {
                let turn = driven_rotation(s, &motions, d, f);
                let before = moved[joint_before(graph, &first, k)];
                let parent_chord = branches[k].parent.map_or_else(UnitQuaternion::identity, |p| chords[p]);
                let chord = if d.sway { parent_chord * turn } else { turn };
                chords.push(chord);
                let on_parent = before.inverse() * chord;
                for (i, &share) in shares[k].iter().enumerate() {
                    let j = first[k] + i;
                    let parent = joints[j].parent.expect("a branch has a parent");
                    moved[j] = if share == 1.0 { chord } else { before * on_parent.powf(share) };
                    // W_j = W_parent * L_j, each W the moved bind pose: L_j = B_p^-1 M_p^-1 M_j B_j.
                    pose[j].rotation =
                        world[parent].rotation.inverse() * moved[parent].inverse() * moved[j] * world[j].rotation;
                }
            }
            pose
        })
        .collect();
    Skeleton {
        variant: s.variant.clone(),
        joints,
        rest_transforms: rest,
        bind_transforms: world,
        local,
        cycle: s.cycle.clone(),
        levels_of_detail: Vec::new(),
        ..*s
    }
}

/// Every mesh's weights to the retargeted skeleton: two influences a point, its segment's joint
/// and the joint before it.
pub fn compute_structure_weights(graph: &PlantGraph) -> Vec<Weights> {
    let first = first_joints(graph);
    graph
        .owners
        .iter()
        .map(|owners| {
            let mut w = Weights {
                element_size: 2,
                joint_indices: Vec::with_capacity(2 * owners.len()),
                joint_weights: Vec::with_capacity(2 * owners.len()),
            };
            for o in owners {
                let (b, i) = (o.branch as usize, o.segment as usize);
                let before = if i == 0 { joint_before(graph, &first, b) } else { first[b] + i - 1 };
                w.joint_indices.extend([(first[b] + i) as u32, before as u32]);
                w.joint_weights.extend([1.0 - o.to_parent, o.to_parent]);
            }
            w
        })
        .collect()
}

/// The joint of branch `k` that turns as its chord does: the segment whose share of the bend is
/// nearest the whole.
fn kept_joint(graph: &PlantGraph, first: &[usize], k: usize) -> usize {
    let shares = bend_shares(&graph.branches[k].axis());
    let nearest = (0..shares.len()).min_by(|&a, &b| (shares[a] - 1.0).abs().total_cmp(&(shares[b] - 1.0).abs()));
    first[k] + nearest.unwrap_or(0)
}

/// How much of its captured joint's motion each target branch keeps: the median, over the
/// branches, of the root-mean-square angle its chord's joint ([`kept_joint`]) turns by in the
/// world against its captured joint's.
pub fn motion_kept(graph: &PlantGraph, target: &Skeleton, s: &Skeleton, drives: &[Drive]) -> f64 {
    let first = first_joints(graph);
    let rms = |sk: &Skeleton| -> Vec<f64> {
        let mut sum = vec![0.0; sk.joints.len()];
        for motions in world_motions(sk) {
            for (j, m) in motions.iter().enumerate() {
                sum[j] += m.angle().powi(2);
            }
        }
        sum.iter().map(|s| (s / sk.frames().max(1) as f64).sqrt()).collect()
    };
    let (moved, captured) = (rms(target), rms(s));
    let mut ratios: Vec<f64> = drives
        .iter()
        .enumerate()
        .filter(|(_, d)| captured[d.joint] > 1e-9)
        .map(|(k, d)| moved[kept_joint(graph, &first, k)] / captured[d.joint])
        .collect();
    crate::numeric::percentile(&mut ratios, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{PlantBranch, PlantGraph, PointOwner};

    #[test]
    fn a_trunk_as_long_as_the_captured_one_turns_as_it_does_about_its_foot() {
        let s = crate::model::skeleton::tests::swinging_file(8, |t| 0.1 * t.sin());
        let trunk = PlantBranch {
            parent: None,
            order: 0,
            base: Vector3::new(0.5, 0.0, 0.0),
            end: Vector3::new(0.5, 1.0, 0.0),
            thickness: 0.05,
            leaves: 0,
            bends: Vec::new(),
            parent_segment: 0,
        };
        let graph = PlantGraph {
            height: 1.0,
            branches: vec![trunk],
            owners: vec![vec![PointOwner { branch: 0, segment: 0, to_parent: 0.25 }]],
            pieces: vec![vec![0]],
            leaf_pieces: vec![false],
            piece_parents: vec![None],
        };
        let drives = match_branches(&graph, &s);
        assert_eq!(drives, [Drive { joint: 0, sway: false, exact: true, phase: 0.0, amplitude: 1.0 }]);
        let t = retarget(&graph, &s, &drives);
        assert_eq!(t.parents(), [None, Some(0), Some(1)], "the anchor, the trunk, its tip");
        for f in 0..8 {
            let (ours, theirs) = (t.world_transforms(f), s.world_transforms(f));
            assert!((ours[0].translation - Vector3::new(0.5, 0.0, 0.0)).norm() < 1e-12, "the anchor stays");
            let moved = ours[1].rotation * t.bind_transforms[1].rotation.inverse();
            let captured = theirs[0].rotation * s.bind_transforms[0].rotation.inverse();
            assert!(moved.angle_to(&captured) < 1e-9, "frame {f}");
            assert!((ours[1].translation - ours[0].translation).norm() < 1e-12, "the trunk turns about its foot");
        }
        let w = compute_structure_weights(&graph);
        assert_eq!(
            (w[0].joint_indices.as_slice(), w[0].joint_weights.as_slice()),
            ([1, 0].as_slice(), [0.75, 0.25].as_slice())
        );
    }

    /// The captured trunk's world motion at `f` from frame 0.
    fn captured_motion(s: &Skeleton, f: usize) -> UnitQuaternion<f64> {
        let motions = world_motions(s);
        motions[f][0] * motions[0][0].inverse()
    }

    #[test]
    fn an_amplitude_scales_the_turn_and_a_phase_shifts_it_in_time() {
        let s = crate::model::skeleton::tests::swinging_file(8, |t| 0.1 * t.sin());
        let motions = world_motions(&s);
        let drive = |phase: f64, amplitude: f64| Drive { joint: 0, sway: false, exact: false, phase, amplitude };
        for f in 0..8 {
            // Half the amplitude: the same turn, half its angle (one axis: slerp from identity).
            let half = driven_rotation(&s, &motions, &drive(0.0, 0.5), f);
            let whole = captured_motion(&s, f);
            assert!((half.angle() - 0.5 * whole.angle()).abs() < 1e-12, "frame {f}");
            assert!(half.angle_to(&UnitQuaternion::identity().slerp(&whole, 0.5)) < 1e-12);
        }
        // Two frames late: frame f turns as the capture did from frame 2 to frame f + 2.
        for f in 0..6 {
            let late = driven_rotation(&s, &motions, &drive(2.0, 1.0), f);
            let expected = motions[f + 2][0] * motions[2][0].inverse();
            assert!(late.angle_to(&expected) < 1e-12, "frame {f}");
        }
    }

    #[test]
    fn a_shifted_time_runs_back_and_forth_in_a_clip_and_around_a_loop() {
        let mut s = crate::model::skeleton::tests::swinging_file(8, |t| 0.1 * t.sin());
        assert_eq!([shifted(&s, 3.5), shifted(&s, 9.0), shifted(&s, -1.0), shifted(&s, 15.0)], [3.5, 5.0, 1.0, 1.0]);
        s.cycle = Some(crate::model::Cycle {
            repeats: 1,
            source_first_frame: 0,
            blend_frames: 0,
            cut_jump: 0.0,
            residual_jump: 0.0,
        });
        assert_eq!([shifted(&s, 3.5), shifted(&s, 9.0), shifted(&s, -1.0)], [3.5, 1.0, 7.0]);
    }

    #[test]
    fn a_bend_spreads_along_a_stem_so_that_its_chord_turns_as_its_drive() {
        // Two segments of 1: the turn grows along the stem, a half at the first, one and a half
        // at the second; one segment turns whole.
        let axis = |n: usize| (0..=n).map(|i| Vector3::new(0.0, i as f64, 0.0)).collect::<Vec<_>>();
        assert_eq!(bend_shares(&axis(1)), [1.0]);
        assert_eq!(bend_shares(&axis(2)), [0.5, 1.5]);
        let shares = bend_shares(&axis(4));
        // Length-weighted, the shares average to the whole: the chord turns as the drive.
        assert!((shares.iter().sum::<f64>() / 4.0 - 1.0).abs() < 1e-12, "{shares:?}");
        let s = crate::model::skeleton::tests::swinging_file(8, |t| 0.1 * t.sin());
        let trunk = PlantBranch {
            parent: None,
            order: 0,
            base: Vector3::zeros(),
            bends: vec![Vector3::new(0.0, 1.0, 0.0)],
            end: Vector3::new(0.0, 2.0, 0.0),
            parent_segment: 0,
            thickness: 0.05,
            leaves: 0,
        };
        let graph = PlantGraph {
            height: 2.0,
            branches: vec![trunk],
            owners: vec![Vec::new()],
            pieces: vec![Vec::new()],
            leaf_pieces: Vec::new(),
            piece_parents: Vec::new(),
        };
        let drive = Drive { joint: 0, sway: false, exact: true, phase: 0.0, amplitude: 1.0 };
        let t = retarget(&graph, &s, &[drive]);
        assert_eq!(t.parents(), [None, Some(0), Some(1), Some(2)], "the anchor, two segments, the tip");
        for f in 0..8 {
            let world = t.world_transforms(f);
            let moved = |j: usize| world[j].rotation * t.bind_transforms[j].rotation.inverse();
            let m = captured_motion(&s, f);
            assert!(moved(1).angle_to(&m.powf(0.5)) < 1e-9, "frame {f}");
            assert!(moved(2).angle_to(&m.powf(1.5)) < 1e-9, "frame {f}");
            // The second joint turns with the first segment's end.
            let end = world[1].translation + world[1].rotation * Vector3::new(0.0, 1.0, 0.0);
            assert!((world[2].translation - end).norm() < 1e-9, "frame {f}");
        }
    }

    #[test]
    fn a_swaying_branch_adds_its_joints_turn_on_its_parent_to_its_parents_motion() {
        let s = crate::model::skeleton::tests::swinging_file(8, |t| 0.1 * t.sin());
        let branch = |parent: Option<usize>, base: Vector3<f64>, end: Vector3<f64>| PlantBranch {
            parent,
            order: usize::from(parent.is_some()),
            base,
            end,
            thickness: 0.02,
            leaves: 0,
            bends: Vec::new(),
            parent_segment: 0,
        };
        let graph = PlantGraph {
            height: 1.5,
            branches: vec![
                branch(None, Vector3::zeros(), Vector3::new(0.0, 1.0, 0.0)),
                branch(Some(0), Vector3::new(0.0, 1.0, 0.0), Vector3::new(0.5, 1.5, 0.0)),
            ],
            owners: vec![Vec::new()],
            pieces: vec![Vec::new()],
            leaf_pieces: Vec::new(),
            piece_parents: Vec::new(),
        };
        let still = Drive { joint: 0, sway: false, exact: true, phase: 0.0, amplitude: 1.0 };
        let sway = Drive { joint: 0, sway: true, exact: false, phase: 0.0, amplitude: 1.0 };
        let t = retarget(&graph, &s, &[still, sway]);
        for f in 0..8 {
            let world = t.world_transforms(f);
            let moved = |j: usize| world[j].rotation * t.bind_transforms[j].rotation.inverse();
            let m = captured_motion(&s, f);
            assert!(moved(1).angle_to(&m) < 1e-9, "the trunk turns as the capture, frame {f}");
            // The child sways on the trunk as the captured trunk on the ground: twice the turn.
            assert!(moved(2).angle_to(&(m * m)) < 1e-9, "frame {f}");
            // It turns about its own pivot, where it meets the trunk's end.
            let trunk_end = world[1].translation + world[1].rotation * Vector3::new(0.0, 1.0, 0.0);
            assert!((world[2].translation - trunk_end).norm() < 1e-9, "frame {f}");
        }
    }
}
