//! Gusty wind and the shrub's response to it. The wind is a breeze with a calm stretch and a few
//! strong gusts; every branch is a damped two-axis angular oscillator driven by the wind, as
//! seen in its own frame, plus a turbulence of its own, its parent's motion composed under it.
//! Leaves add a flutter (twist and bend about their petiole) that grows with the wind.

use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::{Rng, RngExt};

use crate::synth::plant::Plant;

/// The wind over the clip: one strength per frame and which frames are calm or gusty.
#[derive(Debug, Clone)]
pub struct Wind {
    /// Wind strength at each frame, dimensionless (about 0.3 for the breeze, over 1 in gusts).
    pub strength: Vec<f64>,
    /// Frames whose wind is below [`CALM_BELOW`].
    pub calm_frames: Vec<usize>,
    /// Frames whose wind is above [`GUST_ABOVE`].
    pub gust_frames: Vec<usize>,
    breeze_phase: [f64; 2],
    /// What every strength is multiplied by (1 for the default breeze and gusts).
    scale: f64,
    /// Where the wind blows, degrees about +Y from +X (0: to the right on screen).
    pub direction_deg: f64,
    calm: (f64, f64),
    gusts: Vec<(f64, f64)>,
}

/// Wind below this is calm air.
pub const CALM_BELOW: f64 = 0.1;
/// Wind above this is a gust.
pub const GUST_ABOVE: f64 = 0.75;
const GUST_HALF_WIDTH_S: f64 = 0.22;

impl Wind {
    /// Draws the wind of a clip of `frames` frames at `fps`, its strength times `scale`.
    pub fn generate(frames: usize, fps: f64, scale: f64, rng: &mut impl Rng) -> Self {
        let duration = frames as f64 / fps;
        let calm = (0.16 * duration, 0.32 * duration);
        let count = (frames as f64 / 50.0).round().max(1.0) as usize;
        let mut gusts = Vec::with_capacity(count);
        let span = (0.42 * duration, 0.94 * duration);
        for i in 0..count {
            let slot = (span.1 - span.0) / count as f64;
            let centre = span.0 + slot * (i as f64 + 0.5 + 0.3 * (rng.random::<f64>() - 0.5));
            gusts.push((centre, 0.9 + 0.4 * rng.random::<f64>()));
        }
        let breeze_phase = [rng.random::<f64>() * std::f64::consts::TAU, rng.random::<f64>() * std::f64::consts::TAU];
        let mut wind = Self {
            strength: Vec::new(),
            calm_frames: Vec::new(),
            gust_frames: Vec::new(),
            breeze_phase,
            scale,
            direction_deg: 0.0,
            calm,
            gusts,
        };
        wind.strength = (0..frames).map(|f| wind.at(f as f64 / fps)).collect();
        wind.calm_frames = (0..frames).filter(|&f| wind.strength[f] < CALM_BELOW).collect();
        wind.gust_frames = (0..frames).filter(|&f| wind.strength[f] > GUST_ABOVE).collect();
        wind
    }

    /// Wind strength at time `t` seconds (negative times are the pre-roll, a plain breeze).
    pub fn at(&self, t: f64) -> f64 {
        use std::f64::consts::TAU;
        let breeze = 0.3
            + 0.1 * (TAU * t / 3.1 + self.breeze_phase[0]).sin()
            + 0.06 * (TAU * t / 1.3 + self.breeze_phase[1]).sin();
        let ramp = 0.35;
        let (a, b) = self.calm;
        let calm_depth = if t < a - ramp || t > b + ramp {
            0.0
        } else if t < a {
            0.5 - 0.5 * (std::f64::consts::PI * (t - (a - ramp)) / ramp).cos()
        } else if t <= b {
            1.0
        } else {
            0.5 + 0.5 * (std::f64::consts::PI * (t - b) / ramp).cos()
        };
        let gusts: f64 = self.gusts.iter().map(|&(c, amp)| amp * (-((t - c) / GUST_HALF_WIDTH_S).powi(2)).exp()).sum();
        self.scale * (breeze * (1.0 - 0.93 * calm_depth) + gusts)
    }

    /// The wind's direction at time `t`: mostly along +X (to the right on screen), swinging a
    /// little towards and away from the camera; all of it turned about +Y by `direction_deg`.
    pub fn direction(&self, t: f64) -> Vector3<f64> {
        let d =
            Vector3::new(1.0, 0.0, 0.35 * (std::f64::consts::TAU * t / 4.3 + self.breeze_phase[1]).sin()).normalize();
        if self.direction_deg == 0.0 {
            return d;
        }
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.direction_deg.to_radians()) * d
    }
}

/// A branch's own turbulence: a few incommensurate sinusoids per bending axis.
#[derive(Debug, Clone)]
struct Turbulence {
    waves: [[(f64, f64, f64); 3]; 2],
}

impl Turbulence {
    fn draw(rng: &mut impl Rng) -> Self {
        let mut wave = || {
            (0.4 + 2.2 * rng.random::<f64>(), rng.random::<f64>() * std::f64::consts::TAU, 0.5 + rng.random::<f64>())
        };
        Self { waves: [[wave(), wave(), wave()], [wave(), wave(), wave()]] }
    }

    fn at(&self, t: f64) -> Vector2<f64> {
        let axis = |w: &[(f64, f64, f64); 3]| {
            w.iter().map(|&(f, p, a)| a * (std::f64::consts::TAU * f * t + p).sin()).sum::<f64>() / 3.0
        };
        Vector2::new(axis(&self.waves[0]), axis(&self.waves[1]))
    }
}

/// The shrub at one instant: each joint's branch frame and end position, each leaf's frame and
/// petiole position, all in world space.
#[derive(Debug, Clone)]
pub struct Pose {
    pub world_from_joint: Vec<UnitQuaternion<f64>>,
    pub joint_positions: Vec<Vector3<f64>>,
    pub world_from_leaf: Vec<UnitQuaternion<f64>>,
    pub leaf_positions: Vec<Vector3<f64>>,
}

/// Seconds simulated before frame 0, so the clip opens in motion rather than at rest.
const PRE_ROLL_S: f64 = 3.0;
const SUBSTEPS: usize = 12;

/// Simulates the shrub under `wind` and returns its pose at every frame.
pub fn simulate(plant: &Plant, wind: &Wind, frames: usize, fps: f64, rng: &mut impl Rng) -> Vec<Pose> {
    let n = plant.joints.len();
    let turbulence: Vec<Turbulence> = (0..n).map(|_| Turbulence::draw(rng)).collect();
    // Bending angles about the branch's local X and Z axes, and their rates.
    let mut angle = vec![Vector2::<f64>::zeros(); n];
    let mut rate = vec![Vector2::<f64>::zeros(); n];
    let dt = 1.0 / fps / SUBSTEPS as f64;
    let pre_roll_steps = (PRE_ROLL_S * fps).round() as usize * SUBSTEPS;
    let mut poses = Vec::with_capacity(frames);
    let mut world = vec![UnitQuaternion::identity(); n];
    for step in 0..pre_roll_steps + frames * SUBSTEPS {
        let t = (step as f64 - pre_roll_steps as f64) * dt;
        if step >= pre_roll_steps && (step - pre_roll_steps).is_multiple_of(SUBSTEPS) {
            poses.push(pose_of(plant, &world_from_angles(plant, &angle), wind.at(t), t));
        }
        let strength = wind.at(t);
        let air = wind.direction(t) * strength;
        for (i, j) in plant.joints.iter().enumerate().skip(1) {
            let parent = j.parent.map_or(UnitQuaternion::identity(), |p| world[p]);
            let local = (parent * j.parent_from_rest).inverse() * air;
            let gust = turbulence[i].at(t) * (0.12 + 0.35 * strength);
            // Wind along local +X bends the branch's +Y axis towards +X: a negative turn about Z;
            // along +Z, a positive turn about X.
            let target = Vector2::new(local.z, -local.x) * j.gain + gust * j.gain;
            let omega = std::f64::consts::TAU * j.frequency_hz;
            let accel = (target - angle[i]) * omega * omega - rate[i] * (2.0 * j.damping * omega);
            rate[i] += accel * dt;
            angle[i] += rate[i] * dt;
        }
        world = world_from_angles(plant, &angle);
    }
    poses
}

fn bend(angle: &Vector2<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::new(angle.x, 0.0, angle.y))
}

fn world_from_angles(plant: &Plant, angle: &[Vector2<f64>]) -> Vec<UnitQuaternion<f64>> {
    let mut world: Vec<UnitQuaternion<f64>> = Vec::with_capacity(plant.joints.len());
    for (i, j) in plant.joints.iter().enumerate() {
        let parent = j.parent.map_or(UnitQuaternion::identity(), |p| world[p]);
        world.push(parent * j.parent_from_rest * bend(&angle[i]));
    }
    world
}

fn pose_of(plant: &Plant, world: &[UnitQuaternion<f64>], strength: f64, t: f64) -> Pose {
    let mut positions: Vec<Vector3<f64>> = Vec::with_capacity(plant.joints.len());
    for (i, j) in plant.joints.iter().enumerate() {
        let start = j.parent.map_or(Vector3::zeros(), |p| positions[p]);
        positions.push(start + world[i] * Vector3::new(0.0, j.length_m, 0.0));
    }
    let (mut world_from_leaf, mut leaf_positions) = (Vec::new(), Vec::new());
    for leaf in &plant.leaves {
        let branch = world[leaf.terminal];
        let start = plant.joints[leaf.terminal].parent.map_or(Vector3::zeros(), |p| positions[p]);
        let [freq, phase, twist, bend] = leaf.flutter;
        let amplitude = 0.02 + 0.035 * strength.min(1.5);
        let s = (std::f64::consts::TAU * freq * t + phase).sin();
        let c = (std::f64::consts::TAU * 0.7 * freq * t + 1.3 * phase).sin();
        let flutter = UnitQuaternion::from_euler_angles(twist * amplitude * s, bend * amplitude * c, 0.0);
        world_from_leaf.push(branch * leaf.branch_from_leaf * flutter);
        leaf_positions.push(start + branch * leaf.branch_offset);
    }
    Pose { world_from_joint: world.to_vec(), joint_positions: positions, world_from_leaf, leaf_positions }
}
