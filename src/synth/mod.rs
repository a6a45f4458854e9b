//! The synthetic shrub clip, with exact ground truth, for the demo and for tests.
//!
//! There is no public footage of plants in wind on the machines windcap is built on, so the
//! project films its own: [`Shot::build`] grows a procedural 3D shrub (`plant.rs`), blows a gusty
//! wind through it (`wind.rs`) and [`Shot::render`] draws any frame with the crate's own
//! rasteriser (`raster.rs`). [`write_synth`] writes the plant clip, a background-only clip,
//! per-frame coverage masks and `truth.json` (`truth.rs`): the hierarchy, every joint's 2D and
//! 3D path, and every leaf's per-frame image affine.
//!
//! The camera is orthographic, so a leaf's plane maps to the image by an affine map and any
//! point on a leaf at frame 0 can be followed exactly to any later frame. Everything is drawn
//! from one seed: the same seed gives the same bytes.

pub mod filming;
pub mod plant;
pub mod raster;
pub mod target;
pub mod truth;
pub mod wind;

use std::path::Path;

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::footage::{SampleDepth, write_gray_png, write_image, write_png};
use crate::output::{create_dir, write_json};
pub use filming::Filming;
use plant::{Plant, PlantParams, grow_plant};
use raster::{Affine, Canvas};
use wind::{Pose, Wind, simulate};

/// The choices of `windcap synth`.
#[derive(Debug, Clone)]
pub struct SynthOptions {
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    pub background_frames: usize,
    pub fps: f64,
    pub seed: u64,
    /// Number of terminal branches.
    pub terminals: usize,
    pub leaves_per_terminal: usize,
    /// The wind's strength, a multiple of the default breeze and gusts.
    pub wind: f64,
    /// Where the wind blows, degrees about +Y from +X (to the right on screen).
    pub wind_direction_deg: f64,
    /// The chance that a split leans one child towards the camera and one away (the others
    /// spread their children at random around the parent).
    pub toward_camera: f64,
    /// Standard deviation of the sensor noise, in sample units (`[0, 1]`).
    pub noise_sigma: f64,
    /// Camera shake, exposure flicker and scenery behind the plant.
    pub filming: Filming,
    /// Also encode the clip as H.264 (`clip.mp4`, through ffmpeg) at a camera's quality.
    pub video: bool,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            frames: 150,
            background_frames: 30,
            fps: 25.0,
            seed: 1,
            terminals: 8,
            leaves_per_terminal: 36,
            wind: 1.0,
            wind_direction_deg: 0.0,
            toward_camera: 0.5,
            noise_sigma: 0.01,
            filming: Filming::default(),
            video: false,
        }
    }
}

/// Poses averaged over the open shutter for motion blur.
const BLUR_SAMPLES: usize = 4;

/// The orthographic camera: world X to the right, world Y up, looking down -Z.
#[derive(Debug, Clone, Copy)]
pub struct OrthoCamera {
    pub pixels_per_meter: f64,
    /// The image position of the world origin (the trunk base), pixels.
    pub origin_px: (f64, f64),
}

impl OrthoCamera {
    /// The image position of a world point, pixels (OpenCV's convention: the centre of the
    /// top-left pixel is (0, 0), y down).
    pub fn image_from_world(&self, p: &Vector3<f64>) -> (f64, f64) {
        (self.origin_px.0 + self.pixels_per_meter * p.x, self.origin_px.1 - self.pixels_per_meter * p.y)
    }
}

/// A whole synthetic shot: the plant, its wind, its pose at every frame and the camera.
#[derive(Debug, Clone)]
pub struct Shot {
    pub options: SynthOptions,
    pub plant: Plant,
    pub wind: Wind,
    pub poses: Vec<Pose>,
    pub camera: OrthoCamera,
    /// Per frame, the camera's shake: the similarity from frame 0's view to that frame's.
    pub shake: Vec<Affine>,
}

/// What one rendered frame holds besides its colours.
pub struct Rendered {
    pub rgb: Vec<f32>,
    /// Plant coverage of each pixel in `[0, 1]`.
    pub coverage: Vec<f32>,
    /// The leaf on top at each pixel's centre, or -1.
    pub leaf_ids: Vec<i32>,
}

/// Which of the shot's two clips a frame belongs to, for drawing its noise.
#[derive(Debug, Clone, Copy)]
pub enum Take {
    Plant,
    Background,
}

impl Shot {
    /// Grows the plant, draws the wind and simulates the clip.
    pub fn build(options: &SynthOptions) -> Result<Self> {
        check(options)?;
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        let plant = grow_plant(
            &PlantParams {
                terminals: options.terminals,
                leaves_per_terminal: options.leaves_per_terminal,
                toward_camera: options.toward_camera,
            },
            &mut rng,
        );
        let mut wind = Wind::generate(options.frames, options.fps, options.wind, &mut rng);
        wind.direction_deg = options.wind_direction_deg;
        let poses = simulate(&plant, &wind, options.frames, options.fps, &mut rng);
        let camera = frame_camera(&plant, &poses, options.width, options.height);
        let centre = ((options.width as f64 - 1.0) / 2.0, (options.height as f64 - 1.0) / 2.0);
        let shake = (0..options.frames).map(|f| options.filming.shake(options.seed, f, options.fps, centre)).collect();
        Ok(Self { options: options.clone(), plant, wind, poses, camera, shake })
    }

    /// Where world point `p` shows at `frame`, shake and all, pixels.
    pub fn image_from_world(&self, frame: usize, p: &Vector3<f64>) -> (f64, f64) {
        let (x, y) = self.camera.image_from_world(p);
        raster::apply(&self.shake[frame], x, y)
    }

    /// The affine map from leaf `leaf`'s plane (metres) to the image (pixels) at `frame`.
    pub fn image_from_leaf(&self, leaf: usize, frame: usize) -> Affine {
        self.leaf_in(&self.poses[frame], leaf, frame)
    }

    /// Leaf `leaf`'s plane to the image in `pose`, through `frame`'s shake.
    fn leaf_in(&self, pose: &Pose, leaf: usize, frame: usize) -> Affine {
        let r = pose.world_from_leaf[leaf].to_rotation_matrix();
        let s = self.camera.pixels_per_meter;
        let (tx, ty) = self.camera.image_from_world(&pose.leaf_positions[leaf]);
        raster::compose(&self.shake[frame], &[s * r[(0, 0)], s * r[(0, 1)], tx, -s * r[(1, 0)], -s * r[(1, 1)], ty])
    }

    /// The affine map taking a point of leaf `leaf` from its image position at frame 0 to its
    /// image position at `frame`.
    pub fn leaf_motion(&self, leaf: usize, frame: usize) -> Option<Affine> {
        let first = raster::invert(&self.image_from_leaf(leaf, 0))?;
        Some(raster::compose(&self.image_from_leaf(leaf, frame), &first))
    }

    /// Draws `frame` of the plant clip, or of the background clip, with sensor noise if `noisy`.
    pub fn render(&self, frame: usize, take: Take, noisy: bool) -> Rendered {
        let o = &self.options;
        // The scenery stays put in the world: each pixel shows it through the frame's shake.
        let unshake = match take {
            Take::Plant => raster::invert(&self.shake[frame]).expect("a shake is a rotation and a shift"),
            Take::Background => [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        };
        let mut canvas = Canvas::with_backdrop(o.width, o.height, |x, y| {
            let (u, v) = raster::apply(&unshake, x as f64, y as f64);
            o.filming.backdrop(o.seed, u, v, o.width, o.height)
        });
        if let Take::Plant = take {
            let shutter = o.filming.shutter;
            if shutter > 0.0 && o.frames > 1 {
                // Motion blur: the plant drawn at poses spread over the open shutter, averaged
                // (the leaf on top is the one at the frame's own time).
                let clean = canvas.rgb.clone();
                let (mut rgb, mut coverage) = (vec![0f32; clean.len()], vec![0f32; canvas.coverage.len()]);
                for k in 0..BLUR_SAMPLES {
                    let offset = shutter * ((k as f64 + 0.5) / BLUR_SAMPLES as f64 - 0.5);
                    let mut sample = Canvas { rgb: clean.clone(), ..Canvas::new(o.width, o.height) };
                    self.draw_plant(&mut sample, frame, &self.pose_at(frame as f64 + offset));
                    rgb.iter_mut().zip(&sample.rgb).for_each(|(a, b)| *a += b / BLUR_SAMPLES as f32);
                    coverage.iter_mut().zip(&sample.coverage).for_each(|(a, b)| *a += b / BLUR_SAMPLES as f32);
                }
                let mut centre = Canvas::new(o.width, o.height);
                self.draw_plant(&mut centre, frame, &self.poses[frame]);
                canvas = Canvas { rgb, coverage, leaf_ids: centre.leaf_ids, ..canvas };
            } else {
                self.draw_plant(&mut canvas, frame, &self.poses[frame]);
            }
            let gain = o.filming.gain(o.seed, frame, o.fps);
            if gain != 1.0 {
                canvas.rgb.iter_mut().for_each(|v| *v = (*v * gain).clamp(0.0, 1.0));
            }
        }
        if noisy && o.noise_sigma > 0.0 {
            let stream = match take {
                Take::Plant => 1u64,
                Take::Background => 2u64,
            };
            let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
            rng.set_stream(stream << 32 | frame as u64);
            let normal = Normal::new(0.0f32, o.noise_sigma as f32).expect("sigma is finite and positive");
            for v in canvas.rgb.iter_mut() {
                *v = (*v + normal.sample(&mut rng)).clamp(0.0, 1.0);
            }
        }
        Rendered { rgb: canvas.rgb, coverage: canvas.coverage, leaf_ids: canvas.leaf_ids }
    }

    /// The pose at fractional frame `t`: positions blended, rotations interpolated along the
    /// shorter arc, between the frames around it (held at the clip's ends).
    fn pose_at(&self, t: f64) -> Pose {
        let t = t.clamp(0.0, (self.poses.len() - 1) as f64);
        let (a, b) = (t.floor() as usize, (t.ceil() as usize).min(self.poses.len() - 1));
        let w = t - a as f64;
        let (p, q) = (&self.poses[a], &self.poses[b]);
        let lerp = |x: &[Vector3<f64>], y: &[Vector3<f64>]| x.iter().zip(y).map(|(u, v)| u.lerp(v, w)).collect();
        let slerp = |x: &[nalgebra::UnitQuaternion<f64>], y: &[nalgebra::UnitQuaternion<f64>]| {
            x.iter().zip(y).map(|(u, v)| u.try_slerp(v, w, 1e-9).unwrap_or(*u)).collect()
        };
        Pose {
            world_from_joint: slerp(&p.world_from_joint, &q.world_from_joint),
            joint_positions: lerp(&p.joint_positions, &q.joint_positions),
            world_from_leaf: slerp(&p.world_from_leaf, &q.world_from_leaf),
            leaf_positions: lerp(&p.leaf_positions, &q.leaf_positions),
        }
    }

    fn draw_plant(&self, canvas: &mut Canvas, frame: usize, pose: &Pose) {
        enum Item {
            Branch(usize),
            Leaf(usize),
        }
        let mut items: Vec<(f64, Item)> = Vec::new();
        for (i, j) in self.plant.joints.iter().enumerate().skip(1) {
            let start = pose.joint_positions[j.parent.expect("only the base has no parent")];
            items.push((0.5 * (start.z + pose.joint_positions[i].z), Item::Branch(i)));
        }
        for (i, leaf) in self.plant.leaves.iter().enumerate() {
            let centre = pose.leaf_positions[i] + pose.world_from_leaf[i] * Vector3::new(leaf.length_m / 2.0, 0.0, 0.0);
            items.push((centre.z, Item::Leaf(i)));
        }
        items.sort_by(|a, b| a.0.total_cmp(&b.0));
        let s = self.camera.pixels_per_meter;
        for (_, item) in items {
            match item {
                Item::Branch(i) => {
                    let j = &self.plant.joints[i];
                    let start = pose.joint_positions[j.parent.expect("only the base has no parent")];
                    let a = self.image_from_world(frame, &start);
                    let b = self.image_from_world(frame, &pose.joint_positions[i]);
                    canvas.draw_branch(a, b, (s * j.radius_m.0).max(1.5), (s * j.radius_m.1).max(1.5));
                }
                Item::Leaf(i) => canvas.draw_leaf(&self.leaf_in(pose, i, frame), &self.plant.leaves[i], i as i32),
            }
        }
    }
}

fn check(o: &SynthOptions) -> Result<()> {
    let bad = |field: &str, why: String| Err(Error::option(field, why));
    if o.width < 64 || o.height < 48 || o.width > 16384 || o.height > 16384 {
        return bad(
            "width",
            format!(
                "{}x{} (with {}) is outside 64x48 to 16384x16384",
                o.width,
                o.height,
                crate::error::option_ref("height")
            ),
        );
    }
    if o.frames < 2 {
        return bad("frames", format!("{} frames: a clip needs at least 2", o.frames));
    }
    if o.background_frames < 2 {
        return bad("background_frames", format!("{}: the background model needs at least 2", o.background_frames));
    }
    if !(1..=64).contains(&o.terminals) {
        return bad("terminals", format!("{} is outside 1 to 64", o.terminals));
    }
    if !(1..=400).contains(&o.leaves_per_terminal) {
        return bad("leaves_per_terminal", format!("{} is outside 1 to 400", o.leaves_per_terminal));
    }
    if !(o.wind.is_finite() && (0.0..=4.0).contains(&o.wind)) {
        return bad("wind", format!("{} is outside 0 to 4 times the default wind", o.wind));
    }
    if !o.wind_direction_deg.is_finite() {
        return bad("wind_direction_deg", format!("{} is not an angle", o.wind_direction_deg));
    }
    if !(o.toward_camera.is_finite() && (0.0..=1.0).contains(&o.toward_camera)) {
        return bad("toward_camera", format!("{} is not a chance between 0 and 1", o.toward_camera));
    }
    if !(o.noise_sigma.is_finite() && (0.0..0.5).contains(&o.noise_sigma)) {
        return bad("noise_sigma", format!("{} is outside 0 to 0.5", o.noise_sigma));
    }
    if !(o.filming.shake_px.is_finite() && (0.0..=20.0).contains(&o.filming.shake_px)) {
        return bad("shake_px", format!("{} is outside 0 to 20 pixels", o.filming.shake_px));
    }
    if !(o.filming.shutter.is_finite() && (0.0..=1.0).contains(&o.filming.shutter)) {
        return bad("shutter", format!("{} is outside 0 to 1 frame interval", o.filming.shutter));
    }
    if !(o.filming.flicker.is_finite() && (0.0..0.5).contains(&o.filming.flicker)) {
        return bad("flicker", format!("{} is outside 0 to 0.5", o.filming.flicker));
    }
    if !(o.fps.is_finite() && o.fps > 0.0) {
        return bad("fps", format!("{} is not a positive frame rate", o.fps));
    }
    Ok(())
}

/// Frames the whole clip: the scale that fits the plant's extent over every frame into the
/// picture with a margin, the trunk base centred horizontally.
fn frame_camera(plant: &Plant, poses: &[Pose], width: usize, height: usize) -> OrthoCamera {
    let mut all = crate::bounds::Bounds::default();
    for pose in poses {
        let reach = plant.leaves.iter().map(|l| l.length_m).fold(0.0, f64::max);
        pose.joint_positions.iter().for_each(|&p| all.add(p.into()));
        for p in &pose.leaf_positions {
            all.add((p - Vector3::repeat(reach)).into());
            all.add((p + Vector3::repeat(reach)).into());
        }
    }
    let (lo, hi) = (Vector3::from(all.lo), Vector3::from(all.hi));
    let half_width = lo.x.abs().max(hi.x.abs());
    let scale = (0.92 * height as f64 / (hi.y - lo.y)).min(0.94 * width as f64 / (2.0 * half_width));
    let mid_y = 0.5 * (lo.y + hi.y);
    OrthoCamera {
        pixels_per_meter: scale,
        origin_px: ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0 + scale * mid_y),
    }
}

/// Writes the synthetic shot into `out`: `frames/`, `background/`, `coverage/`,
/// `leaf_ids.png` and `truth.json`. Returns the scene.
pub fn write_synth(options: &SynthOptions, out: &Path) -> Result<Shot> {
    let scene = Shot::build(options)?;
    let (frames_dir, background_dir, coverage_dir) = (out.join("frames"), out.join("background"), out.join("coverage"));
    for dir in [&frames_dir, &background_dir, &coverage_dir] {
        create_dir(dir)?;
    }
    let (w, h) = (options.width, options.height);
    let bar = crate::progress::bar(options.frames + options.background_frames, "synth");
    (0..options.frames).into_par_iter().try_for_each(|f| -> Result<()> {
        let r = scene.render(f, Take::Plant, true);
        write_png(&frames_dir.join(format!("frame.{f:04}.png")), w, h, &r.rgb, SampleDepth::U8)?;
        let mask = r.coverage.iter().map(|&c| if c >= 0.5 { 255 } else { 0 }).collect();
        write_gray_png(&coverage_dir.join(format!("frame.{f:04}.png")), w, h, mask)?;
        if f == 0 {
            write_leaf_ids(&out.join("leaf_ids.png"), w, h, &r.leaf_ids)?;
        }
        bar.inc(1);
        Ok(())
    })?;
    (0..options.background_frames).into_par_iter().try_for_each(|f| -> Result<()> {
        let r = scene.render(f, Take::Background, true);
        bar.inc(1);
        write_png(&background_dir.join(format!("background.{f:04}.png")), w, h, &r.rgb, SampleDepth::U8)
    })?;
    bar.finish_and_clear();
    if options.video {
        encode_h264(&frames_dir, options.fps, &out.join("clip.mp4"))?;
    }
    write_json(&out.join("truth.json"), &truth::Truth::of(&scene))?;
    Ok(scene)
}

/// Encodes `frames/frame.%04d.png` as H.264 in `path` as a camera or phone would (yuv420p,
/// constant rate factor 23, ffmpeg's default quality), written to a temporary name first.
fn encode_h264(frames: &Path, fps: f64, path: &Path) -> Result<()> {
    let codec = ["-c:v", "libx264", "-preset", "medium", "-crf", "23", "-pix_fmt", "yuv420p", "-threads", "1"];
    crate::ffmpeg::encode(&["-framerate", &fps.to_string()], &frames.join("frame.%04d.png"), &codec, path)
}

/// Frame 0's topmost leaf per pixel as a 16-bit PNG: the leaf index plus one, 0 where no leaf.
fn write_leaf_ids(path: &Path, width: usize, height: usize, ids: &[i32]) -> Result<()> {
    let img = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(
        width as u32,
        height as u32,
        ids.iter().map(|&i| (i + 1) as u16).collect::<Vec<u16>>(),
    )
    .expect("one id per pixel");
    write_image(path, &img.into())
}
