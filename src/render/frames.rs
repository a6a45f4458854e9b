//! The batch: for each asked frame, deform the plant (windcap's LBS), build the scene, render
//! it, keep the EXR and a PNG preview, and finally a contact sheet. Frames run `jobs` at a
//! time; a frame whose outputs are complete is skipped (unless `force`); a frame that fails is
//! reported and the others go on. Every output is written under a temporary name and renamed.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::colour::to_srgb;
use crate::error::{Error, Result};
use crate::render::asset::RenderAsset;
use crate::render::backend::Backend;
use crate::render::renderer::{check_renderer, render_scene};
use crate::render::scene::{Camera, CameraMove, Look, Scene, SceneMesh, camera_for};

/// The frames to render: `A-B` or `A-BxN` (every Nth), in time codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSpec {
    pub first: i64,
    pub last: i64,
    pub step: i64,
}

impl std::str::FromStr for FrameSpec {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (range, step) = match s.split_once('x') {
            Some((r, n)) => (r, n.parse::<i64>().map_err(|_| format!("'{n}' is not a frame step"))?),
            None => (s, 1),
        };
        let (a, b) = range.split_once('-').ok_or_else(|| format!("'{s}' is not FIRST-LAST or FIRST-LASTxSTEP"))?;
        let first = a.parse::<i64>().map_err(|_| format!("'{a}' is not a frame number"))?;
        let last = b.parse::<i64>().map_err(|_| format!("'{b}' is not a frame number"))?;
        if last < first || step < 1 {
            return Err(format!("'{s}': the range ends before it starts, or the step is below 1"));
        }
        Ok(Self { first, last, step })
    }
}

/// The batch's choices.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    pub renderer: Backend,
    pub camera: CameraMove,
    pub frames: Option<FrameSpec>,
    pub width: usize,
    pub height: usize,
    pub spp: usize,
    pub jobs: usize,
    pub force: bool,
    /// Split the frames into chunks of this many, for a farm; with an index, render only that
    /// chunk (0 is the first).
    pub chunk: Option<(usize, Option<usize>)>,
    /// Keep each rendered frame's scene files (a failed frame's are always kept).
    pub keep_scenes: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            renderer: Backend::default(),
            camera: CameraMove::default(),
            frames: None,
            width: 640,
            height: 480,
            spp: 16,
            jobs: 1,
            force: false,
            chunk: None,
            keep_scenes: true,
        }
    }
}

/// The frames of `spec` split into chunks of `size`: each chunk's time codes.
pub fn chunks(codes: &[i64], size: usize) -> Vec<Vec<i64>> {
    codes.chunks(size.max(1)).map(<[i64]>::to_vec).collect()
}

/// The time codes `o` asks of `asset`: its frames, or all of them.
pub fn frame_codes(asset: &RenderAsset, o: &RenderOptions) -> Vec<i64> {
    let start = asset.start_time_code;
    let spec = o.frames.unwrap_or(FrameSpec { first: start, last: start + asset.frames as i64 - 1, step: 1 });
    (spec.first..=spec.last).step_by(spec.step as usize).collect()
}

/// What the batch did.
#[derive(Debug, Clone, Default)]
pub struct RenderReport {
    /// Frames rendered now, with windcap's own seconds (deform, scene, files, preview) and the
    /// renderer's.
    pub timings: Vec<(f64, f64)>,
    pub rendered: Vec<i64>,
    pub skipped: Vec<i64>,
    pub failed: Vec<(i64, String)>,
    /// Every asked frame's preview that exists, in frame order.
    pub previews: Vec<PathBuf>,
}

impl RenderReport {
    /// The mean seconds a frame rendered now took, windcap's own and the renderer's; `None`
    /// when none was rendered.
    pub fn mean_timings(&self) -> Option<(f64, f64)> {
        let n = self.timings.len() as f64;
        let sum = |pick: fn(&(f64, f64)) -> f64| self.timings.iter().map(pick).sum::<f64>() / n;
        (!self.timings.is_empty()).then(|| (sum(|t| t.0), sum(|t| t.1)))
    }
}

/// Frame `code`'s EXR and preview in `out`.
pub fn frame_files(out: &Path, code: i64) -> (PathBuf, PathBuf) {
    (out.join(format!("frame.{code:04}.exr")), out.join(format!("frame.{code:04}.png")))
}

/// The preview of an EXR: sRGB over a mid-grey background.
fn preview_of(w: usize, h: usize, px: &[[f32; 4]]) -> image::RgbImage {
    let grey = 0.2f32;
    image::RgbImage::from_fn(w as u32, h as u32, |x, y| {
        let [r, g, b, a] = px[y as usize * w + x as usize];
        let a = a.clamp(0.0, 1.0);
        image::Rgb([to_srgb(r + grey * (1.0 - a)), to_srgb(g + grey * (1.0 - a)), to_srgb(b + grey * (1.0 - a))])
    })
}

/// The neutral scene of clip frame `frame` of `asset`: its meshes deformed there, each with its
/// look, seen by `camera`, under windcap's sun and sky, at `spp` samples per pixel.
fn frame_scene(asset: &RenderAsset, frame: usize, camera: Camera, looks: &[Look], spp: usize) -> Scene {
    let meshes = asset
        .meshes()
        .zip(asset.deform(frame))
        .zip(looks)
        .map(|((m, p), look)| SceneMesh {
            name: m.mesh.name.clone(),
            points: p,
            triangles: m.triangles.clone(),
            uvs: m.mesh.uvs.clone(),
            look: look.clone(),
        })
        .collect();
    Scene {
        camera,
        sun_direction: Vector3::new(0.4, 1.0, 0.6).normalize(),
        sun_irradiance: 2.5,
        sky_radiance: 0.6,
        spp: spp.max(1),
        meshes,
    }
}

/// Renders `asset` into `out`.
pub fn render_batch(asset: &RenderAsset, o: &RenderOptions, out: &Path) -> Result<RenderReport> {
    check_renderer(o.renderer.renderer())?;
    if o.width == 0 || o.height == 0 || o.width > 16384 || o.height > 16384 {
        return Err(Error::option("resolution", format!("{}x{} is not a size to render", o.width, o.height)));
    }
    let start = asset.start_time_code;
    let codes = frame_codes(asset, o);
    if let Some(c) = codes.iter().find(|&&c| c < start || c >= start + asset.frames as i64) {
        return Err(Error::option(
            "frames",
            format!("frame {c} is outside the asset's {start}-{}", start + asset.frames as i64 - 1),
        ));
    }
    // The turntable's angle of a frame comes from its place among all the frames asked for,
    // so chunks rendered apart make one orbit.
    let todo: Vec<(usize, i64)> = match o.chunk {
        Some((size, Some(index))) => {
            let all = chunks(&codes, size);
            let chunk = all.get(index).ok_or_else(|| {
                Error::option("chunk_index", format!("chunk {index} of {} (numbered from 0)", all.len()))
            })?;
            codes.iter().copied().enumerate().filter(|(_, c)| chunk.contains(c)).collect()
        }
        _ => codes.iter().copied().enumerate().collect(),
    };
    crate::output::create_dir(out)?;
    crate::output::create_dir(&out.join("logs"))?;
    let (lo, hi) = asset.clip_bounds();
    let materials: Vec<_> = asset.meshes().map(|m| (m.material(), m.mesh.uvs.is_some())).collect();
    let looks = crate::render::looks::prepare_looks(&materials, &out.join("textures"))?;
    let exr_of = |c: i64| frame_files(out, c).0;
    let png_of = |c: i64| frame_files(out, c).1;
    let bar = crate::progress::bar(todo.len(), &format!("render ({})", o.renderer.renderer().name()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs.max(1))
        .build()
        .map_err(|e| Error::option("jobs", e.to_string()))?;
    // Per frame: its seconds (windcap's, the renderer's) when rendered now, None when skipped.
    type Outcome = std::result::Result<Option<(f64, f64)>, String>;
    let results: Vec<(i64, Outcome)> = pool.install(|| {
        todo.par_iter()
            .map(|&(k, code)| {
                let result = (|| -> Result<Option<(f64, f64)>> {
                    if !o.force && exr_of(code).is_file() && png_of(code).is_file() {
                        return Ok(None);
                    }
                    let started = std::time::Instant::now();
                    let frame = (code - start) as usize;
                    let camera = camera_for(o.camera, lo, hi, k, codes.len(), o.width, o.height);
                    let scene = frame_scene(asset, frame, camera, &looks, o.spp);
                    let dir: PathBuf = out.join("scenes").join(format!("{code:04}"));
                    crate::output::create_dir(&dir)?;
                    let (exr, renderer_s) = render_scene(
                        o.renderer.renderer(),
                        &scene,
                        &dir,
                        &out.join("logs").join(format!("{code:04}.log")),
                    )?;
                    // The renderer's image is written again by windcap: one plain layout for
                    // both renderers, without their time stamps, so the same scene gives the
                    // same bytes. The EXR last: a frame counts as done only once it is there.
                    let (w, h, rgba) = crate::footage::read_rgba_exr(&exr)?;
                    let png = preview_of(w, h, &rgba);
                    crate::footage::write_image(&png_of(code), &png.into())?;
                    crate::footage::write_rgba_exr(&exr_of(code), w, h, &rgba)?;
                    if !o.keep_scenes {
                        std::fs::remove_dir_all(&dir).map_err(|e| Error::io(&dir, "remove the rendered scene", e))?;
                    }
                    Ok(Some((started.elapsed().as_secs_f64() - renderer_s, renderer_s)))
                })();
                bar.inc(1);
                (code, result.map_err(|e| e.to_string()))
            })
            .collect()
    });
    bar.finish_and_clear();
    let mut report = RenderReport::default();
    for (code, r) in results {
        match r {
            Ok(Some(t)) => {
                report.rendered.push(code);
                report.timings.push(t);
            }
            Ok(None) => report.skipped.push(code),
            Err(e) => report.failed.push((code, e)),
        }
    }
    report.previews = codes.iter().map(|&c| png_of(c)).filter(|p| p.is_file()).collect();
    // One chunk of a farm's array leaves the sheet to the job after it: tasks running at once
    // would each write it with the frames finished so far.
    // A re-run that rendered nothing leaves the sheet it made before.
    let sheet = out.join("contact_sheet.png");
    let unchanged = report.rendered.is_empty() && sheet.is_file();
    if !matches!(o.chunk, Some((_, Some(_)))) && !unchanged {
        write_contact_sheet(&sheet, &report.previews)?;
    }
    Ok(report)
}

/// The contact sheet of the frames `o` asks of `asset` already rendered into `out` (a farm's
/// last job): every asked frame is `skipped` when its EXR and preview are there, `failed` when
/// not; nothing is rendered.
pub fn assemble(asset: &RenderAsset, o: &RenderOptions, out: &Path) -> Result<RenderReport> {
    let mut report = RenderReport::default();
    for c in frame_codes(asset, o) {
        let (exr, png) = frame_files(out, c);
        match exr.is_file() && png.is_file() {
            true => {
                report.skipped.push(c);
                report.previews.push(png);
            }
            false => report.failed.push((c, format!("not rendered: {} is missing", exr.display()))),
        }
    }
    write_contact_sheet(&out.join("contact_sheet.png"), &report.previews)?;
    Ok(report)
}

/// Assembles `previews` (in order) into `out/movie.mp4` with ffmpeg at `fps`, through a
/// temporary name.
pub fn write_movie(out: &Path, previews: &[PathBuf], fps: f64) -> Result<PathBuf> {
    if previews.is_empty() {
        return Err(Error::option("movie", "no frame has a preview to put in a movie"));
    }
    let list = out.join(".movie-frames.txt");
    // ffmpeg reads a relative path in the list relative to the list's folder, not to where
    // windcap runs: every path goes in absolute.
    let mut text = String::new();
    for p in previews {
        let p = std::path::absolute(p).map_err(|e| Error::io(p, "resolve", e))?;
        text += &format!("file '{}'\n", p.display().to_string().replace('\'', "'\\''"));
    }
    crate::output::write_atomic(&list, |w| w.write_all(text.as_bytes()))?;
    let movie = out.join("movie.mp4");
    let fps = fps.to_string();
    // Even dimensions for yuv420p, which every player reads.
    let codec = ["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-r", &fps];
    let made = crate::ffmpeg::encode(&["-f", "concat", "-safe", "0", "-r", &fps], &list, &codec, &movie);
    let _ = std::fs::remove_file(&list);
    made?;
    Ok(movie)
}

/// A grid of up to 16 of `previews`, evenly chosen, each at most 240 pixels wide.
pub fn write_contact_sheet(path: &Path, previews: &[PathBuf]) -> Result<()> {
    if previews.is_empty() {
        return Ok(());
    }
    let pick: Vec<&PathBuf> = if previews.len() <= 16 {
        previews.iter().collect()
    } else {
        (0..16).map(|i| &previews[i * (previews.len() - 1) / 15]).collect()
    };
    let tiles: Vec<image::RgbImage> = pick
        .iter()
        .map(|p| {
            let img = image::open(p).map_err(|e| Error::invalid(p.display(), e.to_string()))?.to_rgb8();
            let scale = (240.0 / img.width() as f64).min(1.0);
            let (w, h) = (
                ((img.width() as f64 * scale).round() as u32).max(1),
                ((img.height() as f64 * scale).round() as u32).max(1),
            );
            Ok(image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle))
        })
        .collect::<Result<_>>()?;
    let columns = (tiles.len() as f64).sqrt().ceil() as u32;
    let rows = (tiles.len() as u32).div_ceil(columns);
    let (tw, th) = (tiles[0].width(), tiles[0].height());
    let mut sheet = image::RgbImage::from_pixel(columns * (tw + 4) + 4, rows * (th + 4) + 4, image::Rgb([16, 16, 16]));
    for (i, t) in tiles.iter().enumerate() {
        let (cx, cy) = (i as u32 % columns, i as u32 / columns);
        image::imageops::overlay(&mut sheet, t, (4 + cx * (tw + 4)) as i64, (4 + cy * (th + 4)) as i64);
    }
    crate::footage::write_image(path, &sheet.into())
}
