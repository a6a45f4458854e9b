//! Video files, decoded by the `ffmpeg` program (Debian package `ffmpeg`) through the
//! `ffmpeg-sidecar` crate as raw RGB frames on a pipe; the frame rate, size and frame count
//! come from `ffprobe` first, so the clip is known before decoding starts.

use std::path::{Path, PathBuf};

use ffmpeg_sidecar::event::{FfmpegEvent, LogLevel};

use crate::error::{Error, Result, option_ref};
use crate::footage::{Frame, FrameRange, SampleDepth};

/// The extensions read as video, lower case.
pub const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mov", "avi", "mkv"];

/// Whether `path` names a video container windcap reads.
pub fn is_video(path: &Path) -> bool {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .is_some_and(|e| VIDEO_EXTENSIONS.contains(&e.as_str()))
}

/// A probed video: its size, rate and the frames to decode.
#[derive(Debug, Clone)]
pub struct Video {
    path: PathBuf,
    pub width: usize,
    pub height: usize,
    pub fps: f64,
    /// Frames in the selected range.
    pub frame_count: usize,
    /// The number of the first selected frame; the video's own frames count from 0.
    pub first_frame: i64,
    /// The selected frames' time stamps, seconds from the first, where they are unevenly
    /// spaced; `fps` is then the rate of their median spacing.
    pub uneven_times: Option<Vec<f64>>,
}

#[derive(serde::Deserialize)]
struct Probe {
    #[serde(default)]
    streams: Vec<ProbeStream>,
    #[serde(default)]
    packets: Vec<ProbePacket>,
}

#[derive(serde::Deserialize)]
struct ProbePacket {
    pts_time: Option<String>,
}

/// How far a spacing may stray from the median spacing, as a share of it, for the stamps to
/// count as even.
const EVEN_TOLERANCE: f64 = 0.25;

/// The stamps `times` (seconds, presentation order) from the first, and whether they are
/// uneven: a spacing more than [`EVEN_TOLERANCE`] from their median, or a median more than 1%
/// from the nominal `fps`'s. Returns the median spacing's rate beside them.
pub fn time_spacing(times: &[f64], fps: f64) -> (f64, Option<Vec<f64>>) {
    if times.len() < 2 {
        return (fps, None);
    }
    let steps: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let uneven_step = |median: f64| steps.iter().any(|d| (d - median).abs() > EVEN_TOLERANCE * median);
    let mut sorted = steps.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    if median.is_nan() || median <= 0.0 {
        return (fps, None);
    }
    let off_nominal = (median * fps - 1.0).abs() > 0.01;
    if !uneven_step(median) && !off_nominal {
        return (fps, None);
    }
    // The nominal rate where the common spacing is its own; else the spacing's, to a
    // thousandth of a frame per second (a clean rate for USD's time codes).
    let rate = if off_nominal { (1000.0 / median).round() / 1000.0 } else { fps };
    (rate, Some(times.iter().map(|t| t - times[0]).collect()))
}

#[derive(serde::Deserialize)]
struct ProbeStream {
    width: Option<usize>,
    height: Option<usize>,
    r_frame_rate: Option<String>,
    nb_read_packets: Option<String>,
}

fn parse_rate(rate: &str) -> Option<f64> {
    let (n, d) = rate.split_once('/').unwrap_or((rate, "1"));
    let (n, d): (f64, f64) = (n.parse().ok()?, d.parse().ok()?);
    (d > 0.0 && n > 0.0).then_some(n / d)
}

impl Video {
    /// Reads the video's size, frame rate and frame count with `ffprobe`.
    pub fn probe(path: &Path, range: Option<FrameRange>) -> Result<Self> {
        if !path.is_file() {
            return Err(Error::invalid(path.display(), "no such video file"));
        }
        let args = ["-v", "error", "-select_streams", "v:0", "-count_packets", "-show_entries"];
        let entries = ["stream=width,height,r_frame_rate,nb_read_packets:packet=pts_time", "-of", "json"];
        let stdout = crate::ffmpeg::probe(args.iter().chain(&entries), path)?;
        let probe: Probe = serde_json::from_slice(&stdout)
            .map_err(|e| Error::tool("ffprobe", format!("unexpected output for {}: {e}", path.display())))?;
        let stream =
            probe.streams.first().ok_or_else(|| Error::invalid(path.display(), "the file has no video stream"))?;
        let (width, height) = match (stream.width, stream.height) {
            (Some(w), Some(h)) if w > 0 && h > 0 => (w, h),
            _ => return Err(Error::invalid(path.display(), "the video stream has no frame size")),
        };
        let fps = stream.r_frame_rate.as_deref().and_then(parse_rate).ok_or_else(|| {
            Error::invalid(path.display(), format!("the video has no frame rate; give one with {}", option_ref("fps")))
        })?;
        let total: usize = stream.nb_read_packets.as_deref().and_then(|n| n.parse().ok()).unwrap_or(0);
        if total == 0 {
            return Err(Error::invalid(path.display(), "the video has no frames"));
        }
        let (first_frame, frame_count) = match range {
            Some(r) if r.first < 0 || r.last as usize >= total => {
                return Err(Error::invalid(
                    path.display(),
                    format!("frames {}-{} asked for, the video has frames 0-{}", r.first, r.last, total - 1),
                ));
            }
            Some(r) => (r.first, (r.last - r.first + 1) as usize),
            None => (0, total),
        };
        // Presentation times: the packets' stamps in order (decoding order differs where frames
        // are predicted from later ones).
        let mut times: Vec<f64> =
            probe.packets.iter().filter_map(|p| p.pts_time.as_deref().and_then(|t| t.parse().ok())).collect();
        times.sort_by(f64::total_cmp);
        let selected = if times.len() == total {
            &times[first_frame as usize..first_frame as usize + frame_count]
        } else {
            &[][..]
        };
        let (fps, uneven_times) = time_spacing(selected, fps);
        Ok(Self { path: path.to_path_buf(), width, height, fps, frame_count, first_frame, uneven_times })
    }

    /// Starts `ffmpeg` and streams the selected frames.
    pub fn decode(&self) -> Result<Decoded> {
        let mut child = crate::ffmpeg::decode(&self.path)?;
        let events = child.iter().map_err(|e| Error::tool("ffmpeg", format!("cannot read its output: {e}")))?;
        Ok(Decoded { video: self.clone(), events: Box::new(events), child, next: 0, errors: Vec::new(), done: false })
    }
}

/// The frames of a video as `ffmpeg` decodes them.
pub struct Decoded {
    video: Video,
    events: Box<dyn Iterator<Item = FfmpegEvent> + Send>,
    child: ffmpeg_sidecar::child::FfmpegChild,
    /// The number of frames decoded so far, counting from the video's first.
    next: usize,
    errors: Vec<String>,
    done: bool,
}

impl Iterator for Decoded {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        if self.done {
            return None;
        }
        let v = &self.video;
        let end = v.first_frame as usize + v.frame_count;
        for event in self.events.by_ref() {
            match event {
                FfmpegEvent::OutputFrame(f) => {
                    let number = self.next;
                    self.next += 1;
                    if number < v.first_frame as usize {
                        continue;
                    }
                    if (f.width as usize, f.height as usize) != (v.width, v.height) {
                        self.done = true;
                        return Some(Err(Error::invalid(
                            v.path.display(),
                            format!(
                                "frame {number} is {}x{}, the video is {}x{}",
                                f.width, f.height, v.width, v.height
                            ),
                        )));
                    }
                    if self.next >= end {
                        self.done = true;
                        let _ = self.child.kill();
                        let _ = self.child.wait();
                    }
                    return Some(Ok(Frame {
                        index: number - v.first_frame as usize,
                        name: format!("frame.{number:04}"),
                        width: v.width,
                        height: v.height,
                        depth: SampleDepth::U8,
                        rgb: f.data.iter().map(|&b| b as f32 / 255.0).collect(),
                    }));
                }
                FfmpegEvent::Log(LogLevel::Error | LogLevel::Fatal, msg) | FfmpegEvent::Error(msg) => {
                    self.errors.push(msg);
                }
                _ => {}
            }
        }
        self.done = true;
        let _ = self.child.wait();
        let decoded = self.next.saturating_sub(v.first_frame as usize);
        (decoded < v.frame_count).then(|| {
            Err(Error::invalid(
                v.path.display(),
                format!(
                    "the video ended after {decoded} of {} frames (truncated or corrupt?){}",
                    v.frame_count,
                    self.errors.last().map(|e| format!(": ffmpeg said: {e}")).unwrap_or_default()
                ),
            ))
        })
    }
}

impl Drop for Decoded {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rates() {
        assert_eq!(parse_rate("25/1"), Some(25.0));
        assert!((parse_rate("30000/1001").unwrap() - 29.97).abs() < 1e-3);
        assert_eq!(parse_rate("0/0"), None);
    }
}
