//! The neutral scene of one frame, which every renderer backend turns into its own files: a
//! perspective camera, a sun and a sky light, and the deformed meshes with their looks, in
//! windcap's space (metres, Y up, right-handed, +Z towards the front camera). No ground, so
//! that the background stays transparent in the images' alpha.

use nalgebra::{Rotation3, Vector3};

/// How the camera moves over the frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraMove {
    #[default]
    /// A front view, like the footage, framing the plant over the whole clip.
    Fixed,
    /// A full orbit about the plant over the frame range.
    Turntable,
    /// From the front and 35 degrees above, the whole box in view: for a patch of plants.
    Overview,
}

impl CameraMove {
    /// Its name, as a manifest names it (serde's).
    pub fn name(self) -> String {
        serde_json::to_value(self).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
    }
}

/// How far above the horizontal the overview camera looks down, degrees.
pub const OVERVIEW_ELEVATION_DEG: f64 = 35.0;

/// A pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub origin: Vector3<f64>,
    pub target: Vector3<f64>,
    pub up: Vector3<f64>,
    /// Horizontal field of view, degrees.
    pub fov_x_deg: f64,
    pub width: usize,
    pub height: usize,
}

/// One mesh to draw.
#[derive(Debug, Clone)]
pub struct SceneMesh {
    pub name: String,
    pub points: Vec<[f32; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Per point, t up the image; `None` draws the look's colour only.
    pub uvs: Option<Vec<[f32; 2]>>,
    pub look: Look,
}

/// How a mesh looks, as both renderers draw it: the images prepared once for the whole batch
/// (see [`crate::render::looks`]), named relative to the batch's output folder.
#[derive(Debug, Clone, PartialEq)]
pub struct Look {
    /// Diffuse colour, linear RGB, where no texture gives it.
    pub colour: [f32; 3],
    /// The colour texture, sRGB, without alpha.
    pub texture: Option<std::path::PathBuf>,
    /// The opacity, a grey image: thresholded to 0 and 1 for a cut-out, graded for a blend.
    pub opacity: Option<std::path::PathBuf>,
    /// The colour with the opacity as its alpha, for POV-Ray, when an image gives the opacity.
    pub rgba: Option<std::path::PathBuf>,
    /// The opacity where no image gives it (1 is opaque).
    pub constant_opacity: f32,
    /// Lit from both sides (leaf cards).
    pub double_sided: bool,
}

/// Everything a renderer needs for one frame.
#[derive(Debug, Clone)]
pub struct Scene {
    pub camera: Camera,
    /// The direction the sunlight comes from (towards the sun), unit.
    pub sun_direction: Vector3<f64>,
    pub sun_irradiance: f64,
    pub sky_radiance: f64,
    pub spp: usize,
    pub meshes: Vec<SceneMesh>,
}

/// The horizontal field of view of every windcap camera, degrees.
pub const FOV_X_DEG: f64 = 30.0;

/// The camera for frame `k` of `count` rendered frames, framing the box `lo`-`hi` (the plant
/// over the whole clip) with a margin, from the front or around the orbit.
pub fn camera_for(
    mv: CameraMove,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    k: usize,
    count: usize,
    width: usize,
    height: usize,
) -> Camera {
    let centre = 0.5 * (lo + hi);
    let size = hi - lo;
    let aspect = width as f64 / height.max(1) as f64;
    let tan_half = (FOV_X_DEG.to_radians() / 2.0).tan();
    if mv == CameraMove::Overview {
        let e = OVERVIEW_ELEVATION_DEG.to_radians();
        let back = Vector3::new(0.0, e.sin(), e.cos());
        let (forward, right) = (-back, Vector3::x());
        let up = right.cross(&forward);
        // The least distance at which every corner of the box is inside both fields of view:
        // a corner at c from the centre needs |c.right| <= tan_x (d + c.forward), and so on.
        let tan_y = tan_half / aspect;
        let mut distance = 0.0f64;
        for corner in 0..8 {
            let pick = |bit: usize, a: f64, b: f64| if corner & bit == 0 { a } else { b };
            let c = Vector3::new(pick(1, lo.x, hi.x), pick(2, lo.y, hi.y), pick(4, lo.z, hi.z)) - centre;
            let needed = (c.dot(&right).abs() / tan_half).max(c.dot(&up).abs() / tan_y) - c.dot(&forward);
            distance = distance.max(needed);
        }
        let origin = centre + 1.08 * distance * back;
        return Camera { origin, target: centre, up: Vector3::y(), fov_x_deg: FOV_X_DEG, width, height };
    }
    // The box seen from any side around Y is at most this wide.
    let across = match mv {
        CameraMove::Fixed | CameraMove::Overview => size.x,
        CameraMove::Turntable => size.x.hypot(size.z),
    };
    let half_width = (0.5 * across).max(0.5 * size.y * aspect) * 1.15;
    let depth = match mv {
        CameraMove::Fixed | CameraMove::Overview => size.z,
        CameraMove::Turntable => size.x.hypot(size.z),
    };
    let distance = half_width / tan_half + 0.5 * depth;
    let angle = match mv {
        CameraMove::Fixed | CameraMove::Overview => 0.0,
        CameraMove::Turntable => std::f64::consts::TAU * k as f64 / count.max(1) as f64,
    };
    let offset = Rotation3::from_axis_angle(&Vector3::y_axis(), angle) * Vector3::new(0.0, 0.0, distance);
    Camera { origin: centre + offset, target: centre, up: Vector3::y(), fov_x_deg: FOV_X_DEG, width, height }
}

impl Camera {
    /// The pixel (x right, y down; OpenCV's convention) where world point `p` lands, if in front.
    pub fn project(&self, p: &Vector3<f64>) -> Option<(f64, f64)> {
        let forward = (self.target - self.origin).normalize();
        let right = forward.cross(&self.up).normalize();
        let up = right.cross(&forward);
        let d = p - self.origin;
        let z = d.dot(&forward);
        if z <= 0.0 {
            return None;
        }
        let tan_half = (self.fov_x_deg.to_radians() / 2.0).tan();
        let (x, y) = (d.dot(&right) / (z * tan_half), d.dot(&up) / (z * tan_half));
        let w = self.width as f64;
        Some((0.5 * w * (1.0 + x) - 0.5, 0.5 * self.height as f64 - 0.5 * w * y - 0.5))
    }
}

/// The renderers' unit tests' fixture: a batch folder holding a frame's folder (`frame_0001/`)
/// and the images of its looks (`looks/`), and a scene of two meshes, a textured, cut-out,
/// two-sided triangle and a plain one without UVs, half transparent.
#[cfg(test)]
pub(crate) struct TestFrame {
    /// Kept for its lifetime: the folder goes with it.
    _batch: tempfile::TempDir,
    pub frame: std::path::PathBuf,
    pub scene: Scene,
}

#[cfg(test)]
pub(crate) fn test_frame() -> TestFrame {
    let batch = tempfile::tempdir().unwrap();
    let frame = batch.path().join("frame_0001");
    std::fs::create_dir(&frame).unwrap();
    let scene = two_triangles(batch.path());
    TestFrame { _batch: batch, frame, scene }
}

/// The words a renderer's command passes its program.
#[cfg(test)]
pub(crate) fn command_args(cmd: &std::process::Command) -> Vec<String> {
    cmd.get_args().map(|a| a.to_string_lossy().into_owned()).collect()
}

#[cfg(test)]
fn two_triangles(dir: &std::path::Path) -> Scene {
    std::fs::create_dir_all(dir.join("looks")).unwrap();
    for image in ["leaf", "leaf_alpha", "leaf_rgba"] {
        std::fs::write(dir.join(format!("looks/{image}.png")), b"").unwrap();
    }
    let card = Look {
        colour: [0.1, 0.5, 0.2],
        texture: Some(dir.join("looks/leaf.png")),
        opacity: Some(dir.join("looks/leaf_alpha.png")),
        rgba: Some(dir.join("looks/leaf_rgba.png")),
        constant_opacity: 1.0,
        double_sided: true,
    };
    let plain =
        Look { texture: None, opacity: None, rgba: None, constant_opacity: 0.25, double_sided: false, ..card.clone() };
    let mesh = |name: &str, uvs, look| SceneMesh {
        name: name.into(),
        points: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 2.0, -0.5]],
        triangles: vec![[0, 1, 2]],
        uvs,
        look,
    };
    Scene {
        camera: Camera {
            origin: Vector3::new(0.0, 1.0, 5.0),
            target: Vector3::new(0.0, 1.0, 0.0),
            up: Vector3::y(),
            fov_x_deg: FOV_X_DEG,
            width: 64,
            height: 48,
        },
        sun_direction: Vector3::new(0.0, 0.6, 0.8),
        sun_irradiance: 3.0,
        sky_radiance: 0.5,
        spp: 16,
        meshes: vec![mesh("card", Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 0.75]]), card), mesh("plain", None, plain)],
    }
}
