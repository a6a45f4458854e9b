//! The command line: `args.rs` holds what the user typed; this file resolves it into the
//! library's option structs, complete before any work starts, and runs the stage.

pub mod args;

use std::path::Path;

use crate::error::Result;
use crate::footage::{Clip, OpenOptions};
use crate::mask::{Background, MaskOptions, run_mask};
use crate::synth::{SynthOptions, write_synth};
use args::{ClipArgs, Command, DemoArgs, MaskArgs, SynthArgs};

/// Runs one parsed command line.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Synth(a) => synth(&a),
        Command::Mask(a) => mask(&a),
        Command::Demo(a) => demo(&a),
    }
}

fn open_options(a: &ClipArgs) -> OpenOptions {
    OpenOptions { frames: a.frames, fps: a.fps, deinterlace: a.deinterlace }
}

fn synth_options(a: &SynthArgs) -> SynthOptions {
    SynthOptions {
        width: a.width,
        height: a.height,
        frames: a.frames,
        background_frames: a.background_frames,
        fps: a.fps,
        seed: a.seed,
        terminals: a.terminals,
        leaves_per_terminal: a.leaves,
        noise_sigma: a.noise,
    }
}

fn synth(a: &SynthArgs) -> Result<()> {
    let options = synth_options(a);
    let scene = write_synth(&options, &a.out)?;
    println!(
        "synth: {} frames + {} background frames at {}x{}, {} joints, {} leaves, {} gust and {} calm frames -> {}",
        options.frames,
        options.background_frames,
        options.width,
        options.height,
        scene.plant.joints.len(),
        scene.plant.leaves.len(),
        scene.wind.gust_frames.len(),
        scene.wind.calm_frames.len(),
        a.out.display()
    );
    Ok(())
}

fn mask(a: &MaskArgs) -> Result<()> {
    let open = open_options(&a.clip);
    let clip = Clip::open(&a.clip.clip, &open)?;
    let background = if a.background.as_os_str() == "median" {
        Background::Median
    } else {
        Background::Clip(Clip::open(&a.background, &OpenOptions { frames: None, ..open })?)
    };
    let options = MaskOptions { confidence: a.confidence, min_sigma: a.min_sigma, clean_radius: a.clean };
    run_mask_and_report(&clip, &background, &options, &a.out)
}

fn run_mask_and_report(clip: &Clip, background: &Background, options: &MaskOptions, out: &Path) -> Result<()> {
    let report = run_mask(clip, background, options, out)?;
    let mean = report.foreground_fraction.iter().sum::<f64>() / report.frames.max(1) as f64;
    println!("mask: {} frames, {:.1}% plant on average -> {}", report.frames, 100.0 * mean, out.display());
    Ok(())
}

fn demo(a: &DemoArgs) -> Result<()> {
    let synth_dir = a.out.join("synth");
    let options = SynthOptions { seed: a.seed, frames: a.frames, ..SynthOptions::default() };
    println!("demo 1/2: synthesising a wind-blown shrub ({} frames) into {}", options.frames, synth_dir.display());
    write_synth(&options, &synth_dir)?;
    println!("demo 2/2: masking the plant against its background");
    let clip = Clip::open(&synth_dir.join("frames"), &OpenOptions::default())?;
    let background = Background::Clip(Clip::open(&synth_dir.join("background"), &OpenOptions::default())?);
    run_mask_and_report(&clip, &background, &MaskOptions::default(), &a.out)?;
    println!("demo: done; outputs in {}", a.out.display());
    Ok(())
}
