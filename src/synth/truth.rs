//! `truth.json`: the synthetic shot's ground truth, as later stages' tests read it. Its JSON
//! Schema is `schemas/truth.schema.json`.

use serde::{Deserialize, Serialize};

use crate::synth::Shot;

/// Leaves are grown facing the camera within 35 degrees and the wind turns them far less than a
/// right angle, so the map of a leaf's plane to the image at frame 0 is always invertible.
const FACING: &str = "a leaf's frame-0 image map is invertible";

/// The identifier in `truth.json`'s `format` field.
pub const FORMAT: &str = "windcap-synth-truth";

/// The ground truth of a synthetic shot.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Truth {
    pub format: String,
    pub version: u32,
    pub seed: u64,
    pub width: usize,
    pub height: usize,
    pub fps: f64,
    pub frames: usize,
    pub background_frames: usize,
    pub first_frame: i64,
    pub camera: TruthCamera,
    /// The joint tree, parents first; joint 0 is the trunk base.
    pub joints: Vec<TruthJoint>,
    /// The terminal joints (branch ends carrying leaves), in joint order.
    pub terminals: Vec<usize>,
    pub leaves: Vec<TruthLeaf>,
    /// Wind strength at each frame.
    pub wind: Vec<f64>,
    pub gust_frames: Vec<usize>,
    pub calm_frames: Vec<usize>,
    /// Per frame, the camera's shake `[a, b, tx, ty]` (`x' = a x - b y + tx`,
    /// `y' = b x + a y + ty`) from frame 0's view to that frame's, which the joints' and leaves'
    /// image positions include: the plant's own motion is theirs mapped back through its inverse.
    /// Absent for a locked-off camera.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_motion: Option<Vec<[f64; 4]>>,
    /// Per frame, the exposure's gain (absent where it is steady).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exposure: Option<Vec<f32>>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TruthCamera {
    /// Always `"orthographic"`.
    pub model: String,
    pub pixels_per_meter: f64,
    /// The 2x4 matrix taking homogeneous world points (metres, Y up) to pixels.
    pub image_from_world: [[f64; 4]; 2],
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TruthJoint {
    pub id: usize,
    pub name: String,
    /// The parent joint, -1 for the base.
    pub parent: i64,
    pub depth: usize,
    pub terminal: bool,
    /// Length of the branch ending at this joint, metres (0 for the base).
    pub length_m: f64,
    /// Image position at each frame, pixels.
    pub positions_2d: Vec<[f64; 2]>,
    /// World position at each frame, metres.
    pub positions_3d: Vec<[f64; 3]>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TruthLeaf {
    pub id: usize,
    /// The terminal joint whose branch carries this leaf.
    pub terminal: usize,
    pub length_m: f64,
    pub width_m: f64,
    /// Leaf plane (metres from the petiole: along, across) to image at frame 0, row-major 2x3.
    pub image_from_leaf_0: [f64; 6],
    /// Per frame, the row-major 2x3 affine taking a point's image position at frame 0 to its
    /// image position at that frame (the identity at frame 0).
    pub motion: Vec<[f64; 6]>,
}

impl Truth {
    /// The truth of `scene`.
    pub fn of(scene: &Shot) -> Self {
        let o = &scene.options;
        let frames = o.frames;
        let cam = scene.camera;
        let joints = scene
            .plant
            .joints
            .iter()
            .enumerate()
            .map(|(id, j)| TruthJoint {
                id,
                name: if id == 0 { "base".into() } else { format!("joint{id}") },
                parent: j.parent.map_or(-1, |p| p as i64),
                depth: j.depth,
                terminal: j.terminal,
                length_m: j.length_m,
                positions_2d: (0..frames)
                    .map(|f| {
                        let (x, y) = scene.image_from_world(f, &scene.poses[f].joint_positions[id]);
                        [x, y]
                    })
                    .collect(),
                positions_3d: (0..frames).map(|f| scene.poses[f].joint_positions[id].into()).collect(),
            })
            .collect();
        let leaves = scene
            .plant
            .leaves
            .iter()
            .enumerate()
            .map(|(id, leaf)| TruthLeaf {
                id,
                terminal: leaf.terminal,
                length_m: leaf.length_m,
                width_m: leaf.width_m,
                image_from_leaf_0: scene.image_from_leaf(id, 0),
                motion: (0..frames)
                    .map(|f| scene.leaf_motion(id, f).expect(FACING))
                    .map(|m| m.map(round_affine))
                    .collect(),
            })
            .collect();
        let s = cam.pixels_per_meter;
        Self {
            format: FORMAT.into(),
            version: 1,
            seed: o.seed,
            width: o.width,
            height: o.height,
            fps: o.fps,
            frames,
            background_frames: o.background_frames,
            first_frame: 0,
            camera: TruthCamera {
                model: "orthographic".into(),
                pixels_per_meter: s,
                image_from_world: [[s, 0.0, 0.0, cam.origin_px.0], [0.0, -s, 0.0, cam.origin_px.1]],
            },
            joints,
            terminals: scene.plant.joints.iter().enumerate().filter(|(_, j)| j.terminal).map(|(i, _)| i).collect(),
            leaves,
            wind: scene.wind.strength.clone(),
            gust_frames: scene.wind.gust_frames.clone(),
            calm_frames: scene.wind.calm_frames.clone(),
            camera_motion: (o.filming.shake_px > 0.0)
                .then(|| scene.shake.iter().map(|m| [m[0], m[3], m[2], m[5]].map(round_affine)).collect()),
            exposure: (o.filming.flicker > 0.0)
                .then(|| (0..frames).map(|f| o.filming.gain(o.seed, f, o.fps)).collect()),
        }
    }
}

/// Nine significant digits keep `truth.json` small and still place points to 1e-5 px.
fn round_affine(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 9 - v.abs().log10().ceil() as i32;
    let scale = 10f64.powi(digits);
    (v * scale).round() / scale
}
