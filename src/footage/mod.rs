//! Stage 1, footage: reading a clip of frames from disk.
//!
//! A clip is a directory of frames, a printf-style pattern (`shot/plate.%04d.exr`, also
//! `plate.####.exr`) or a video file decoded through `ffmpeg`. [`Clip::open`] resolves the
//! source and checks it up front (every frame present, one size, a known format); then
//! [`Clip::frames`] streams the frames in order, a few decoded ahead in parallel, so no stage
//! holds more of a clip than it asks to keep. Every frame comes as RGB `f32` samples: integer
//! formats scaled to `[0, 1]` as stored (display values), EXR values passed through (linear).
//!
//! Start with [`Clip::open`]. The formats live in `image.rs` (PNG, JPEG, EXR), `sequence.rs`
//! (directories and patterns), `video.rs` (ffmpeg) and `fields.rs` (deinterlacing).

mod fields;
mod image;
pub mod openexr;
mod sequence;
mod video;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The time code of a clip's first frame by default: the studio convention, which masks, the
/// skeleton's USD and the renders all number frames from.
pub const STUDIO_FIRST_FRAME: i64 = 1001;

pub use fields::FieldOrder;
pub use image::{read_image, write_gray_png, write_image, write_png};
pub use openexr::{MAX_PIXELS, check_exr_size, read_rgba_exr, write_exr, write_rgba_exr};
pub use sequence::FrameRange;

/// How the samples of a frame were stored, so outputs derived from it can keep the precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleDepth {
    /// 8-bit integer samples (PNG, JPEG, most video).
    U8,
    /// 16-bit integer samples (16-bit PNG).
    U16,
    /// Floating-point samples (OpenEXR).
    F32,
}

/// One decoded frame: `width * height` RGB triples, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The frame's position in the clip, from 0.
    pub index: usize,
    /// The name outputs derived from this frame are given (the input file's stem).
    pub name: String,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// How the source stored its samples.
    pub depth: SampleDepth,
    /// Interleaved RGB samples, `3 * width * height` of them.
    pub rgb: Vec<f32>,
}

impl Frame {
    /// This frame as an 8-bit RGB image, samples clamped to `[0, 1]`, for pictures.
    pub fn to_rgb8(&self) -> ::image::RgbImage {
        let bytes = self.rgb.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
        ::image::RgbImage::from_raw(self.width as u32, self.height as u32, bytes).expect("one RGB triple per pixel")
    }

    /// The luminance plane (Rec. 709 weights) of this frame.
    pub fn luma(&self) -> Vec<f32> {
        self.rgb.chunks_exact(3).map(crate::colour::luma).collect()
    }
}

/// What a clip is, known before any frame is decoded.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ClipInfo {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Frames per second.
    pub fps: f64,
    /// Number of frames (fields, when deinterlaced).
    pub frame_count: usize,
    /// The frame number of the first frame (from the file names, or 0).
    pub first_frame: i64,
    /// How the source stores its samples.
    pub depth: SampleDepth,
    /// Each frame's time stamp in seconds from the first, where the video's frames are unevenly
    /// spaced (dropped frames, a variable frame rate); `None` where they are even, and `fps`
    /// then is the rate they were taken at. With uneven stamps, `fps` is the rate of their most
    /// common spacing.
    pub frame_times: Option<Vec<f64>>,
}

/// How to open a clip: the choices a user makes on the command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OpenOptions {
    /// Only these frame numbers (inclusive).
    pub frames: Option<FrameRange>,
    /// Frame rate to use instead of the video's own, or of the default 25 for sequences.
    pub fps: Option<f64>,
    /// Split each frame into two fields, in this order.
    pub deinterlace: Option<FieldOrder>,
}

/// The frame rate assumed for image sequences when none is given.
pub const DEFAULT_SEQUENCE_FPS: f64 = 25.0;

/// An opened clip: its info, and where its frames come from.
#[derive(Debug, Clone)]
pub struct Clip {
    info: ClipInfo,
    /// One name per source frame.
    source_names: Vec<String>,
    /// One name per output frame (two per source frame when deinterlaced).
    names: Vec<String>,
    source: Source,
    deinterlace: Option<FieldOrder>,
}

#[derive(Debug, Clone)]
enum Source {
    Images(Vec<PathBuf>),
    Video(video::Video),
}

impl Clip {
    /// Opens the clip at `spec`: a directory of frames, a frame pattern or a video file.
    pub fn open(spec: &Path, options: &OpenOptions) -> Result<Self> {
        if let Some(fps) = options.fps
            && !(fps.is_finite() && fps > 0.0)
        {
            return Err(Error::option("fps", format!("{fps} is not a positive frame rate")));
        }
        let (mut info, source_names, source) = if let Some(pattern) = sequence::Pattern::parse(spec) {
            let seq = pattern.resolve(options.frames)?;
            open_images(seq, options)?
        } else if spec.is_dir() {
            let seq = sequence::list_directory(spec, options.frames)?;
            open_images(seq, options)?
        } else if video::is_video(spec) {
            let v = video::Video::probe(spec, options.frames)?;
            let names = (0..v.frame_count).map(|i| format!("frame.{:04}", v.first_frame as usize + i)).collect();
            // A rate the user gives replaces the video's own time stamps.
            let times = v.uneven_times.clone().filter(|_| options.fps.is_none());
            let info = ClipInfo {
                width: v.width,
                height: v.height,
                fps: options.fps.unwrap_or(v.fps),
                frame_count: v.frame_count,
                first_frame: v.first_frame,
                depth: SampleDepth::U8,
                frame_times: times.filter(|_| options.deinterlace.is_none()),
            };
            (info, names, Source::Video(v))
        } else if !spec.exists() {
            return Err(Error::invalid(spec.display(), "no such file or folder"));
        } else if image::is_image(spec) {
            let seq = sequence::Sequence { paths: vec![spec.to_path_buf()], first_frame: 0 };
            open_images(seq, options)?
        } else {
            return Err(Error::not_supported(
                spec.display(),
                "unknown footage format: give a folder of frames (PNG, JPEG, EXR), a pattern \
                 such as plate.%04d.exr, or a video (.mp4, .mov, .avi, .mkv)",
            ));
        };
        let names = match options.deinterlace {
            Some(_) => {
                info.frame_count *= 2;
                info.fps *= 2.0;
                source_names.iter().flat_map(|n| [format!("{n}_f0"), format!("{n}_f1")]).collect()
            }
            None => source_names.clone(),
        };
        Ok(Self { info, source_names, names, source, deinterlace: options.deinterlace })
    }

    /// What the clip is.
    pub fn info(&self) -> &ClipInfo {
        &self.info
    }

    /// The name of each frame, for naming derived outputs.
    pub fn frame_names(&self) -> &[String] {
        &self.names
    }

    /// Streams the frames in order; each is decoded when the iterator reaches it (timed as
    /// `decode` by the profile of the thread that asks for them, on whichever thread decodes).
    pub fn frames(&self) -> Result<Frames> {
        let recorder = crate::profile::current();
        let inner: Box<dyn Iterator<Item = Result<Frame>> + Send> = match &self.source {
            Source::Images(paths) => Box::new(ImageFrames {
                files: paths.iter().cloned().zip(self.source_names.iter().cloned()).collect(),
                size: (self.info.width, self.info.height),
                next: 0,
                decoded: std::collections::VecDeque::new(),
                recorder,
            }),
            // ffmpeg decodes in a process of its own: what is timed is reading its frames.
            Source::Video(v) => {
                let mut decoding = v.decode()?;
                Box::new(std::iter::from_fn(move || recorder.alongside("decode", || decoding.next())))
            }
        };
        let inner = match self.deinterlace {
            Some(order) => Box::new(fields::Fields::new(inner, order)),
            None => inner,
        };
        Ok(Frames { inner })
    }

    /// Decodes frame `index` alone (0 is the clip's first), for clips of image files read out
    /// of order (a matte beside its plate).
    pub fn read_frame(&self, index: usize) -> Result<Frame> {
        let Source::Images(paths) = &self.source else {
            return Err(Error::not_supported("footage", "reading one frame of a video alone: give image files"));
        };
        if self.deinterlace.is_some() {
            return Err(Error::not_supported("footage", "reading one field of an interlaced clip alone"));
        }
        let path = paths.get(index).ok_or_else(|| {
            Error::invalid("footage", format!("frame {index} is past the clip's {} frames", paths.len()))
        })?;
        let frame = image::read_image(path)?;
        Ok(Frame { index, name: self.source_names[index].clone(), ..frame })
    }

    /// Decodes every frame; for tests and small clips only.
    pub fn read_all(&self) -> Result<Vec<Frame>> {
        self.frames()?.collect()
    }
}

fn open_images(seq: sequence::Sequence, options: &OpenOptions) -> Result<(ClipInfo, Vec<String>, Source)> {
    let first = seq.paths.first().ok_or_else(|| Error::invalid("footage", "the clip has no frames"))?;
    let (width, height, depth) = image::read_header(first)?;
    for path in &seq.paths[1..] {
        let (w, h, _) = image::read_header(path)?;
        if (w, h) != (width, height) {
            return Err(Error::invalid(
                path.display(),
                format!(
                    "frame is {w}x{h}, but {} is {width}x{height}: all frames of a clip must have one size",
                    first.display()
                ),
            ));
        }
    }
    let names =
        seq.paths.iter().map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()).collect();
    let info = ClipInfo {
        width,
        height,
        fps: options.fps.unwrap_or(DEFAULT_SEQUENCE_FPS),
        frame_count: seq.paths.len(),
        first_frame: seq.first_frame,
        depth,
        frame_times: None,
    };
    Ok((info, names, Source::Images(seq.paths)))
}

/// Applies `f` to every frame of `clip`, a few frames at a time in parallel, with a progress
/// bar labelled `label`; returns the results in frame order. At most two frames per thread are
/// held at once.
pub fn map_frames<T: Send>(clip: &Clip, label: &str, f: impl Fn(&Frame) -> Result<T> + Sync) -> Result<Vec<T>> {
    use rayon::prelude::*;
    let bar = crate::progress::bar(clip.info().frame_count, label);
    let mut out = Vec::with_capacity(clip.info().frame_count);
    let mut frames = clip.frames()?;
    let batch = 2 * rayon::current_num_threads();
    loop {
        let chunk: Vec<Frame> = frames.by_ref().take(batch).collect::<Result<_>>()?;
        if chunk.is_empty() {
            break;
        }
        let results: Vec<T> = chunk.par_iter().map(&f).collect::<Result<_>>()?;
        bar.inc(chunk.len() as u64);
        out.extend(results);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// The frames of an image sequence, decoded a few at a time in parallel (one per thread, twice
/// over), handed out in order.
struct ImageFrames {
    files: Vec<(PathBuf, String)>,
    size: (usize, usize),
    next: usize,
    decoded: std::collections::VecDeque<Result<Frame>>,
    recorder: crate::profile::Recorder,
}

impl ImageFrames {
    fn decode(&self, index: usize) -> Result<Frame> {
        let (path, name) = &self.files[index];
        let frame = self.recorder.alongside("decode", || image::read_image(path))?;
        let (w, h) = self.size;
        if (frame.width, frame.height) != (w, h) {
            return Err(Error::invalid(
                path.display(),
                format!("frame is {}x{}, the clip is {w}x{h}", frame.width, frame.height),
            ));
        }
        Ok(Frame { index, name: name.clone(), ..frame })
    }
}

impl Iterator for ImageFrames {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        use rayon::prelude::*;
        if self.decoded.is_empty() && self.next < self.files.len() {
            let end = (self.next + 2 * rayon::current_num_threads()).min(self.files.len());
            let batch: Vec<Result<Frame>> = (self.next..end).into_par_iter().map(|i| self.decode(i)).collect();
            self.decoded.extend(batch);
            self.next = end;
        }
        self.decoded.pop_front()
    }
}

/// The frames of a clip, decoded one at a time.
pub struct Frames {
    inner: Box<dyn Iterator<Item = Result<Frame>> + Send>,
}

impl Iterator for Frames {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        self.inner.next()
    }
}
