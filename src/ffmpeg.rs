//! The one way windcap starts `ffmpeg` and `ffprobe` (Debian's `ffmpeg`): probing and decoding
//! footage (`footage::video`), encoding the synthetic clip's H.264 (`synth`) and the render's
//! movie (`render::frames`). Every launch that fails because the program is missing says how to
//! install it; an encode writes to a temporary name and renames it into place only when ffmpeg
//! succeeded.

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

use ffmpeg_sidecar::child::FfmpegChild;
use ffmpeg_sidecar::command::FfmpegCommand;

use crate::error::{Error, Result};

/// What to tell a user whose machine has no ffmpeg.
pub const INSTALL_HINT: &str = "is not installed or not on PATH; install it with `apt-get install ffmpeg` (Debian, Ubuntu) or your system's package manager";

/// The error of a launch of `tool` that failed.
fn launch_error(tool: &str, e: std::io::Error) -> Error {
    match e.kind() {
        std::io::ErrorKind::NotFound => Error::tool(tool, INSTALL_HINT),
        _ => Error::tool(tool, format!("cannot run: {e}")),
    }
}

/// Runs `ffprobe` with `args` on `path`: its standard output, or the error naming `path` with
/// what ffprobe said.
pub fn probe<I, S>(args: I, path: &Path) -> Result<Vec<u8>>
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let output = Command::new(ffmpeg_sidecar::ffprobe::ffprobe_path())
        .args(args)
        .arg(path)
        .output()
        .map_err(|e| launch_error("ffprobe", e))?;
    if !output.status.success() {
        let said = String::from_utf8_lossy(&output.stderr);
        return Err(Error::invalid(path.display(), format!("not a readable video: {}", said.trim())));
    }
    Ok(output.stdout)
}

/// Starts decoding `path`'s first video stream to raw frames, as they come.
pub fn decode(path: &Path) -> Result<FfmpegChild> {
    FfmpegCommand::new()
        .hide_banner()
        .input(path)
        .args(["-map", "0:v:0", "-vsync", "passthrough"])
        .rawvideo()
        .spawn()
        .map_err(|e| launch_error("ffmpeg", e))
}

/// Encodes `out` with ffmpeg from `input` (read with the options `input_args`, its format and
/// rate), with the options `output_args` (the codec), through a temporary name beside `out`
/// that is renamed to it once ffmpeg has succeeded.
pub fn encode(input_args: &[&str], input: &Path, output_args: &[&str], out: &Path) -> Result<()> {
    let partial = out.with_extension("partial.mp4");
    let output = Command::new(ffmpeg_sidecar::paths::ffmpeg_path())
        .args(["-v", "error", "-y"])
        .args(input_args)
        .arg("-i")
        .arg(input)
        .args(output_args)
        .arg(&partial)
        .output()
        .map_err(|e| launch_error("ffmpeg", e))?;
    if !output.status.success() {
        let _ = std::fs::remove_file(&partial);
        let said = String::from_utf8_lossy(&output.stderr);
        return Err(Error::tool("ffmpeg", format!("could not make {}: {}", out.display(), said.trim())));
    }
    std::fs::rename(&partial, out).map_err(|e| Error::io(out, "rename into place", e))
}
