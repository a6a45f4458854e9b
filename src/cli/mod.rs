//! The command line: [`args`] holds what the user typed (clap's derive, the only place it is
//! used); this file resolves it into the library's option types, complete before any work
//! starts, calls the one [`crate::pipeline`] function of the command, and prints its report.
//! [`flag`] maps the library's option names back to flags for error messages.

pub mod args;
pub mod choices;
mod outcome;
mod resolve;
pub mod values;

use crate::author::cycle::LoopOptions;
use crate::author::retime::RetimeOptions;
use crate::author::wind::WindOptions;
use crate::cluster::hierarchy::ClusterOptions;
use crate::error::{Error, Result};
use crate::footage::{Clip, OpenOptions};
use crate::mask::MaskOptions;
use crate::pipeline::authoring::{SkeletonInOut, make_loop_asset, retime_asset, scatter_plant, wind_asset};
use crate::pipeline::bind::{bind, synth_mesh};
use crate::pipeline::extract::ExtractOptions;
use crate::pipeline::outcome::Summary;
use args::Command;
use resolve::{
    batch_run, bind_options, cluster_options, mask_options, open_clip_and_background, render, scatter_options,
    skeleton_options, synth_options, track_options,
};

/// Runs one parsed command line. Its words go to standard output, or with `json` to standard
/// error with one JSON object (`schemas/run.schema.json`) on standard output, the error's too
/// when it fails; warnings always go to standard error.
pub fn run(cli: args::Cli) -> Result<()> {
    let started = std::time::Instant::now();
    let name = cli.command.name();
    let json = cli.json;
    // `--json` changes what is printed, not what is written: outputs record the rest. A batch's
    // outputs record the batch and its manifest alone, the same however it is run (every clip
    // here, or a stage of a clip at a time on a farm, into any folder).
    let arguments = match &cli.command {
        Command::Batch(a) => vec!["batch".to_string(), a.manifest.display().to_string()],
        _ => std::env::args().skip(1).filter(|a| a != "--json").collect(),
    };
    crate::provenance::set(arguments, cli.command.source().map(|p| p.display().to_string()));
    let (result, profile) = crate::profile::record(|| execute(cli.command, json));
    let seconds = started.elapsed().as_secs_f64();
    match result {
        Ok(Done { text, outcome, failure }) => {
            warn(&outcome.warnings);
            if json {
                eprintln!("{text}");
                println!("{}", outcome::run_json(&outcome, seconds, &profile, failure.as_ref()));
            } else {
                println!("{text}");
            }
            failure.map_or(Ok(()), Err)
        }
        Err(e) => {
            if json {
                let empty = crate::pipeline::outcome::Outcome { command: name, ..Default::default() };
                println!("{}", outcome::run_json(&empty, seconds, &profile, Some(&e)));
            }
            Err(e)
        }
    }
}

/// A command line clap refused: with `--json` anywhere on it, the usage error as the run's JSON
/// object too (exit code 2), so a script reading standard output sees it.
pub fn usage_error(e: &clap::Error) {
    use clap::error::ErrorKind::{DisplayHelp, DisplayVersion};
    if !matches!(e.kind(), DisplayHelp | DisplayVersion) && std::env::args().any(|a| a == "--json") {
        let message = e.render().to_string();
        println!("{}", outcome::usage_json(message.trim(), e.exit_code()));
    }
}

/// What a command did: what it said, its outcome, and the error it ends with after writing
/// what it could (failed frames, failed clips).
struct Done {
    text: String,
    outcome: crate::pipeline::outcome::Outcome,
    failure: Option<Error>,
}

/// The summary's words and outcome.
fn done(summary: &impl Summary) -> Result<Done> {
    Ok(Done { text: summary.to_string(), outcome: summary.outcome(), failure: None })
}

/// The summary's words and outcome, and the error it ends with.
fn done_or_failed(summary: &impl Summary, failure: Option<Error>) -> Result<Done> {
    Ok(Done { failure, ..done(summary)? })
}

fn execute(command: Command, json: bool) -> Result<Done> {
    use crate::pipeline::extract as x;
    match command {
        Command::Synth(a) => done(&crate::pipeline::synth(&synth_options(&a), &a.out)?),
        Command::Mask(a) => {
            let (clip, background) = open_clip_and_background(&a.input)?;
            let options = MaskOptions { start_time_code: a.start_frame, ..mask_options(&a.mask) };
            done(&x::mask(&clip, &background, &options, &a.out)?)
        }
        Command::Track(a) => {
            let options = track_options(&a.track)?;
            let (clip, background) = open_clip_and_background(&a.input)?;
            done(&x::track(&clip, &background, &options, &a.out, a.overlay.as_deref())?)
        }
        Command::Cluster(a) => {
            let options = ClusterOptions { save_distances: a.save_distances.clone(), ..cluster_options(&a.cluster) };
            let tracks = crate::track::read_tracks(&a.tracks)?;
            let clip = a.clip.as_deref().map(|c| Clip::open(c, &OpenOptions::default())).transpose()?;
            done(&x::cluster(&tracks, &options, &a.out, clip.as_ref())?)
        }
        Command::Skeleton(a) => {
            let options = skeleton_options(&a.skeleton)?;
            let tracks = crate::track::read_tracks(&a.tracks)?;
            let hierarchy = crate::cluster::hierarchy::read_hierarchy(&a.hierarchy)?;
            let clip = a.clip.as_deref().map(|c| Clip::open(c, &OpenOptions::default())).transpose()?;
            done(&x::skeleton(&tracks, &hierarchy, &options, &a.out, clip.as_ref())?)
        }
        Command::Extract(a) => {
            // Every option is resolved, and every input opened, before any work starts.
            let o = ExtractOptions {
                track: track_options(&a.track)?,
                cluster: cluster_options(&a.cluster),
                skeleton: skeleton_options(&a.skeleton)?,
            };
            let (clip, background) = open_clip_and_background(&a.input)?;
            done(&x::extract(&clip, &background, &o, &a.out)?)
        }
        Command::SynthMesh(a) => {
            let (levels, triangles, seed) = (a.levels, a.triangles, a.seed);
            let o = crate::synth::target::TargetOptions { levels, triangles, seed, ..Default::default() };
            done(&synth_mesh(&o, &a.out, a.instanced_leaves)?)
        }
        Command::Bind(a) => done(&bind(&bind_options(&a)?)?),
        Command::Batch(a) => {
            use crate::pipeline::batch::{plan_batch, run_batch};
            let how = batch_run(&a)?;
            let summary = run_batch(&plan_batch(&a.manifest, &a.out)?, how)?;
            done_or_failed(&summary, summary.failure())
        }
        Command::Render(a) => {
            let summary = render(&a)?;
            done_or_failed(&summary, summary.failure())
        }
        Command::Loop(a) => {
            let io = SkeletonInOut { skeleton: a.skeleton, out: a.out, name: a.name };
            let cycle = LoopOptions::for_length(a.length);
            let o = LoopOptions {
                tolerance: a.tolerance.unwrap_or(cycle.tolerance),
                blend: a.blend,
                repeats: a.repeats,
                ..cycle
            };
            done(&make_loop_asset(&io, &o)?)
        }
        Command::Retime(a) => {
            let io = SkeletonInOut { skeleton: a.skeleton, out: a.out, name: a.name };
            let o = RetimeOptions { strength: a.strength, mirror: a.mirror, speed: a.speed };
            done(&retime_asset(&io, &o)?)
        }
        Command::Wind(a) => {
            let io = SkeletonInOut { skeleton: a.skeleton, out: a.out, name: a.name };
            let o = WindOptions {
                seconds: a.seconds,
                strength: a.strength,
                direction_deg: a.direction,
                gustiness: a.gustiness,
                seed: a.seed,
                looped: a.looped,
            };
            done(&wind_asset(&io, a.model.as_deref(), &o)?)
        }
        Command::Scatter(a) => done(&scatter_plant(&a.plant, &scatter_options(&a), &a.out, &a.name)?),
        Command::Demo(a) => {
            // Each stage's line as it finishes: the demo is long.
            let say = |line: String| if json { eprintln!("{line}") } else { println!("{line}") };
            let o = crate::pipeline::demo::DemoOptions { out: a.out, seed: a.seed, frames: a.frames };
            done(&crate::pipeline::demo::demo(&o, &mut { say })?)
        }
    }
}

/// The flag of the library option `field`, as clap knows it: the argument whose id is the
/// field's name (`args.rs` gives a flag named otherwise its field's id); a field no flag sets
/// shows as its name with dashes.
pub fn flag(field: &str) -> String {
    use clap::CommandFactory as _;
    let cli = args::Cli::command();
    long_flag(std::iter::once(&cli).chain(cli.get_subcommands()), field)
}

/// The flag of the option `field` of `subcommand`, as [`flag`] finds it but in that subcommand
/// (and the options every subcommand takes): the table farm scripts spell their tasks with.
pub fn flag_in(subcommand: &str, field: &str) -> String {
    use clap::CommandFactory as _;
    let cli = args::Cli::command();
    long_flag(std::iter::once(&cli).chain(cli.find_subcommand(subcommand)), field)
}

fn long_flag<'a>(commands: impl Iterator<Item = &'a clap::Command>, field: &str) -> String {
    let long = commands
        .flat_map(|c| c.get_arguments())
        .find(|a| a.get_id() == field)
        .and_then(|a| a.get_long().map(str::to_string));
    format!("--{}", long.unwrap_or_else(|| field.replace('_', "-")))
}

/// Shows each warning on standard error, its option names as flags.
fn warn<'a>(warnings: impl IntoIterator<Item = &'a String>) {
    for w in warnings {
        eprintln!("windcap: warning: {}", crate::error::render_options(w, flag));
    }
}

#[cfg(test)]
mod tests;
