//! Helpers shared by the integration tests: small synthetic clips and the windcap binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use windcap::footage::{Frame, SampleDepth};
use windcap::synth::{Shot, SynthOptions, Take};

/// A small synthetic shot: 96x72 pixels, `frames` frames, fixed seed.
pub fn small_options(frames: usize) -> SynthOptions {
    SynthOptions { width: 96, height: 72, frames, background_frames: 4, seed: 7, ..SynthOptions::default() }
}

/// The noisy plant frames of a small synthetic shot, as decoded frames would be (8-bit values).
pub fn small_frames(frames: usize) -> Vec<Frame> {
    let o = small_options(frames);
    let scene = Shot::build(&o).unwrap();
    (0..frames)
        .map(|f| Frame {
            index: f,
            name: format!("frame.{f:04}"),
            width: o.width,
            height: o.height,
            depth: SampleDepth::U8,
            rgb: scene.render(f, Take::Plant, true).rgb.iter().map(|&v| (v * 255.0).round() / 255.0).collect(),
        })
        .collect()
}

/// Runs the windcap binary with `args`.
pub fn windcap(args: &[&str]) -> Output {
    windcap_with_path(args, None)
}

/// Runs the windcap binary with `args` in the folder `dir`.
pub fn windcap_in(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_windcap")).args(args).current_dir(dir).output().expect("the windcap binary runs")
}

/// Runs the windcap binary with `args` and, if given, `PATH` replaced.
pub fn windcap_with_path(args: &[&str], path: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_windcap"));
    cmd.args(args);
    if let Some(p) = path {
        cmd.env("PATH", p);
    }
    cmd.output().expect("the windcap binary runs")
}

/// Synthesises a small shot (160x120, 8 frames, 4 background frames) into `dir/s` and tracks
/// `features` features of it into `dir/t/tracks.json`, through the binary.
pub fn small_tracked_shot(dir: &Path, features: usize) -> PathBuf {
    let d = |p: &str| dir.join(p).to_str().unwrap().to_string();
    ok(&windcap(&[
        "synth",
        "--out",
        &d("s"),
        "--width",
        "160",
        "--height",
        "120",
        "--frames",
        "8",
        "--background-frames",
        "4",
    ]));
    ok(&windcap(&[
        "track",
        &d("s/frames"),
        "--background",
        &d("s/background"),
        "--out",
        &d("t"),
        "--features",
        &features.to_string(),
    ]));
    dir.join("t/tracks.json")
}

/// [`small_tracked_shot`], clustered into 3 groups (`dir/c`) and made a skeleton (`dir/k`)
/// with `skeleton_args` besides.
pub fn small_skeleton(dir: &Path, features: usize, skeleton_args: &[&str]) -> PathBuf {
    let d = |p: &str| dir.join(p).to_str().unwrap().to_string();
    small_tracked_shot(dir, features);
    ok(&windcap(&["cluster", &d("t/tracks.json"), "--out", &d("c"), "--groups", "3"]));
    let mut args = vec!["skeleton", &d("t/tracks.json"), "--hierarchy", &d("c/hierarchy.json"), "--out", &d("k")]
        .into_iter()
        .map(str::to_string)
        .collect::<Vec<_>>();
    args.extend(skeleton_args.iter().map(|a| a.to_string()));
    ok(&windcap(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    dir.join("k/skeleton.usda")
}

/// Asserts that a run of the binary succeeded, showing its standard error where it did not.
pub fn ok(out: &Output) {
    assert!(out.status.success(), "{}", stderr(out));
}

/// The binary's standard error as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Writes `frames` into `dir` as `name.%04d.png` (8-bit), numbered from `first`.
pub fn write_png_sequence(dir: &Path, name: &str, first: i64, frames: &[Frame]) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let path = dir.join(format!("{name}.{:04}.png", first + i as i64));
            windcap::footage::write_png(&path, f.width, f.height, &f.rgb, SampleDepth::U8).unwrap();
            path
        })
        .collect()
}

/// Runs `ffmpeg` with `args`, panicking with its output if it fails.
pub fn ffmpeg(args: &[&str]) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg is installed (tools/test.sh installs it)");
    assert!(out.status.success(), "ffmpeg failed: {}", String::from_utf8_lossy(&out.stderr));
}
