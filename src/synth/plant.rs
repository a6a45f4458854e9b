//! The procedural shrub: a trunk, a branching hierarchy of joints and clusters of leaves at the
//! branch ends, all in the plant's rest pose. World space is Y-up, metres, the trunk base at the
//! origin; the camera looks down -Z, so +Z points at it.

use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, RngExt};

/// One joint of the shrub. PlantJoint 0 is the trunk base (the root, fixed); every other joint is
/// the end of the branch that runs to it from its parent joint.
#[derive(Debug, Clone)]
pub struct PlantJoint {
    /// The parent joint, `None` for the base.
    pub parent: Option<usize>,
    /// Number of branches from the base to this joint (the trunk's end has depth 1).
    pub depth: usize,
    /// The branch's rotation relative to its parent branch's frame; the branch runs along its
    /// own local +Y.
    pub parent_from_rest: UnitQuaternion<f64>,
    /// Length of the branch ending at this joint, metres.
    pub length_m: f64,
    /// Radius of the branch where it starts and where it ends, metres.
    pub radius_m: (f64, f64),
    /// Natural frequency of the branch's sway, Hz.
    pub frequency_hz: f64,
    /// Damping ratio of the sway.
    pub damping: f64,
    /// Bending in radians per unit of wind.
    pub gain: f64,
    /// Whether the branch carries leaves (it has no children).
    pub terminal: bool,
}

/// One leaf card: an ellipse in its own plane, attached rigidly to its terminal branch apart
/// from a small flutter of its own.
#[derive(Debug, Clone)]
pub struct Leaf {
    /// The terminal joint whose branch carries the leaf.
    pub terminal: usize,
    /// The petiole's position in the terminal branch's frame.
    pub branch_offset: Vector3<f64>,
    /// The leaf frame in the terminal branch's frame: x along the blade, y across it, z normal.
    pub branch_from_leaf: UnitQuaternion<f64>,
    /// Blade length and width, metres.
    pub length_m: f64,
    pub width_m: f64,
    /// Base colour, display RGB.
    pub colour: [f32; 3],
    /// Seed of the leaf's speckle texture.
    pub texture_seed: u64,
    /// Flutter frequency (Hz), phase (radians) and amplitude scale of twist and bend.
    pub flutter: [f64; 4],
}

/// The shrub in its rest pose.
#[derive(Debug, Clone)]
pub struct Plant {
    pub joints: Vec<PlantJoint>,
    pub leaves: Vec<Leaf>,
}

/// Shape parameters of the generated shrub.
#[derive(Debug, Clone)]
pub struct PlantParams {
    /// Number of terminal branches (branch ends carrying leaves).
    pub terminals: usize,
    /// Leaves on each terminal branch.
    pub leaves_per_terminal: usize,
    /// The chance that a split is turned to lean one child towards the camera and one away.
    pub toward_camera: f64,
}

fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// Grows a shrub: the trunk's end is split breadth first, into two or three children, until
/// there are `terminals` branch ends. One split in two is turned so one child leans towards the
/// camera and one away, so their leaves overlap on screen.
pub fn grow_plant(params: &PlantParams, rng: &mut impl Rng) -> Plant {
    let trunk_tilt = UnitQuaternion::from_euler_angles(uniform(rng, -0.06, 0.06), 0.0, uniform(rng, -0.06, 0.06));
    let mut joints = vec![
        PlantJoint {
            parent: None,
            depth: 0,
            parent_from_rest: UnitQuaternion::identity(),
            length_m: 0.0,
            radius_m: (0.0, 0.0),
            frequency_hz: 0.0,
            damping: 0.0,
            gain: 0.0,
            terminal: false,
        },
        PlantJoint {
            parent: Some(0),
            depth: 1,
            parent_from_rest: trunk_tilt,
            length_m: 0.11,
            radius_m: (0.010, 0.0075),
            frequency_hz: uniform(rng, 0.8, 1.0),
            damping: 0.15,
            gain: 0.04,
            terminal: true,
        },
    ];
    let mut ends = std::collections::VecDeque::from([1usize]);
    while ends.len() < params.terminals.max(1) {
        let p = ends.pop_front().expect("there is always a branch end");
        let room = params.terminals - ends.len();
        let k = if room >= 3 && rng.random::<f64>() < 0.35 { 3 } else { 2 };
        joints[p].terminal = false;
        let toward_camera = rng.random::<f64>() < params.toward_camera;
        let azimuth0 = if toward_camera {
            std::f64::consts::FRAC_PI_2 + uniform(rng, -0.5, 0.5)
        } else {
            uniform(rng, 0.0, std::f64::consts::TAU)
        };
        let parent = joints[p].clone();
        for i in 0..k {
            let azimuth = azimuth0 + i as f64 * std::f64::consts::TAU / k as f64 + uniform(rng, -0.3, 0.3);
            let tilt = uniform(rng, 0.45, 0.8);
            let depth = parent.depth + 1;
            let r0 = parent.radius_m.1;
            joints.push(PlantJoint {
                parent: Some(p),
                depth,
                parent_from_rest: UnitQuaternion::from_axis_angle(&Vector3::y_axis(), azimuth)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), tilt),
                length_m: parent.length_m * uniform(rng, 0.78, 0.92),
                radius_m: (r0 * 0.8, r0 * 0.6),
                frequency_hz: 0.75 * 1.22f64.powi(depth as i32 - 1) * uniform(rng, 0.85, 1.15),
                damping: uniform(rng, 0.10, 0.18),
                gain: [0.04, 0.04, 0.07, 0.09, 0.11, 0.12][depth.min(5)],
                terminal: true,
            });
            ends.push_back(joints.len() - 1);
        }
    }
    let leaves = grow_leaves(&joints, params, rng);
    Plant { joints, leaves }
}

/// The leaves of `joints`' terminal branches, `params.leaves_per_terminal` each: a cluster
/// around each branch's outer end, each blade facing the camera within 35 degrees.
fn grow_leaves(joints: &[PlantJoint], params: &PlantParams, rng: &mut impl Rng) -> Vec<Leaf> {
    let rest = rest_world_from_joint(joints);
    let mut leaves = Vec::new();
    for (t, joint) in joints.iter().enumerate().filter(|(_, j)| j.terminal) {
        let world_from_branch = rest[t];
        for _ in 0..params.leaves_per_terminal {
            // A cluster around the branch's outer end: a ball, flattened along the branch.
            let offset = loop {
                let v = Vector3::new(uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0), uniform(rng, -1.0, 1.0));
                if v.norm_squared() <= 1.0 {
                    break v;
                }
            };
            let centre = Vector3::new(0.0, 0.85 * joint.length_m, 0.0);
            let branch_offset = centre + offset.component_mul(&Vector3::new(0.068, 0.052, 0.068));
            // The blade points away from the cluster's centre as seen from the camera, its
            // normal within 35 degrees of the view direction.
            let world_dir = world_from_branch * offset;
            let spin = world_dir.y.atan2(world_dir.x) + uniform(rng, -0.6, 0.6);
            let tilt_axis = uniform(rng, 0.0, std::f64::consts::TAU);
            let world_from_leaf = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0)),
                uniform(rng, 0.0, 0.6),
            ) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
            let green = uniform(rng, 0.38, 0.58) as f32;
            leaves.push(Leaf {
                terminal: t,
                branch_offset,
                branch_from_leaf: world_from_branch.inverse() * world_from_leaf,
                length_m: uniform(rng, 0.048, 0.058),
                width_m: uniform(rng, 0.023, 0.028),
                colour: [green * uniform(rng, 0.35, 0.6) as f32, green, green * uniform(rng, 0.2, 0.45) as f32],
                texture_seed: rng.random(),
                flutter: [
                    uniform(rng, 1.5, 3.5),
                    uniform(rng, 0.0, std::f64::consts::TAU),
                    uniform(rng, 0.6, 1.2),
                    uniform(rng, 0.3, 0.7),
                ],
            });
        }
    }
    leaves
}

/// Each joint's branch frame in world space at rest (no wind). Joints are stored parents first.
pub fn rest_world_from_joint(joints: &[PlantJoint]) -> Vec<UnitQuaternion<f64>> {
    let mut out: Vec<UnitQuaternion<f64>> = Vec::with_capacity(joints.len());
    for j in joints {
        let parent = j.parent.map_or(UnitQuaternion::identity(), |p| out[p]);
        out.push(parent * j.parent_from_rest);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn grows_the_asked_number_of_terminals_parents_first() {
        for terminals in [1, 2, 5, 8, 13] {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(terminals as u64);
            let plant = grow_plant(
                &PlantParams { terminals: terminals.max(1), leaves_per_terminal: 3, toward_camera: 0.5 },
                &mut rng,
            );
            let ends = plant.joints.iter().filter(|j| j.terminal).count();
            assert_eq!(ends, terminals.max(1));
            assert_eq!(plant.leaves.len(), 3 * ends);
            for (i, j) in plant.joints.iter().enumerate().skip(1) {
                assert!(j.parent.unwrap() < i);
            }
        }
    }
}
