//! The command line against the library: its defaults are the library's, its flags are how
//! errors name the library's options.

use clap::{CommandFactory as _, Parser as _};

use super::resolve::*;
use super::*;
use crate::author::scatter::ScatterOptions;
use crate::footage::OpenOptions;
use crate::pipeline::bind::BindOptions;
use crate::render::frames::RenderOptions;

fn parse(words: &[&str]) -> Command {
    args::Cli::try_parse_from(std::iter::once("windcap").chain(words.iter().copied())).unwrap().command
}

#[test]
fn the_command_line_is_well_formed() {
    args::Cli::command().debug_assert();
}

#[test]
fn a_command_given_no_options_resolves_to_the_librarys_defaults() {
    let Command::Extract(a) = parse(&["extract", "clip", "--out", "o"]) else { panic!() };
    let o = ExtractOptions {
        track: track_options(&a.track).unwrap(),
        cluster: cluster_options(&a.cluster),
        skeleton: skeleton_options(&a.skeleton).unwrap(),
    };
    assert_eq!(o, ExtractOptions::default());
    assert_eq!(clip_input(&a.input).open, OpenOptions::default());
    let Command::Mask(a) = parse(&["mask", "clip", "--out", "o"]) else { panic!() };
    assert_eq!(MaskOptions { start_time_code: a.start_frame, ..mask_options(&a.mask) }, MaskOptions::default());
    let Command::Bind(a) = parse(&["bind", "--skeleton", "s.usda", "--mesh", "m.glb", "--out", "p.usda"]) else {
        panic!()
    };
    let expected = BindOptions::new("s.usda".into(), "m.glb".into(), "p.usda".into());
    assert_eq!(bind_options(&a).unwrap(), expected);
    let Command::Render(a) = parse(&["render", "p.usda", "--out", "r"]) else { panic!() };
    assert_eq!(render_options(&a).unwrap(), RenderOptions::default());
    let Command::Loop(a) = parse(&["loop", "s.usda", "--out", "l.usda"]) else { panic!() };
    let o = LoopOptions::for_length(a.length);
    assert_eq!((o, a.blend, a.repeats, a.name.as_str()), (LoopOptions::default(), 12, 2, "Plant"));
    let Command::Retime(a) = parse(&["retime", "s.usda", "--out", "r.usda"]) else { panic!() };
    assert_eq!(RetimeOptions { strength: a.strength, mirror: a.mirror, speed: a.speed }, RetimeOptions::default());
    let Command::Synth(a) = parse(&["synth", "--out", "s"]) else { panic!() };
    let d = crate::synth::SynthOptions::default();
    assert_eq!(
        (a.width, a.height, a.frames, a.seed, a.leaves, a.noise),
        (d.width, d.height, d.frames, d.seed, 36, 0.01)
    );
    let Command::Scatter(a) = parse(&["scatter", "p.usda", "--out", "patch.usda"]) else { panic!() };
    let d = ScatterOptions::default();
    assert_eq!((a.count, a.area.0, a.seed, a.scale_jitter, a.strength_jitter), (d.count, d.area, d.seed, 0.15, 0.25));
}

#[test]
fn library_options_show_as_the_flags_clap_knows() {
    for (field, shown) in [
        ("half_window", "--window"),
        ("candidates_factor", "--candidates"),
        ("keep_partial", "--all-tracks"),
        ("clean_radius", "--clean"),
        ("base_px", "--base"),
        ("world_from_skel", "--skeleton-transform"),
        ("leaves_per_terminal", "--leaves"),
        ("plant_height", "--plant-height"),
        ("min_groups", "--min-groups"),
        ("chunk_index", "--chunk-index"),
        ("shutter", "--shutter"),
    ] {
        assert_eq!(flag(field), shown, "{field}");
    }
}

/// The words of a farm task, as the shell hands them to windcap, parsed again.
fn parse_task(task: &crate::farm::Invocation, index: &str) -> Command {
    let words = task.words(flag_in, index).unwrap();
    args::Cli::try_parse_from(&words).unwrap_or_else(|e| panic!("{words:?}: {e}")).command
}

#[test]
fn a_render_farm_task_resolves_to_the_options_it_was_written_from() {
    let template = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/mitsuba.xml");
    for words in [
        vec![
            "render",
            "p.usda",
            "--renderer",
            "mitsuba",
            "--mitsuba-variant",
            "scalar_spectral",
            "--scene-template",
            template,
        ],
        vec!["render", "p.usda", "--renderer", "povray", "--povray", "tools/test.sh", "--camera", "turntable"],
        vec!["render", "p.usda", "--camera", "overview", "--frames", "1001-1010x3", "--resolution", "320x240"],
        vec!["render", "p.usda", "--spp", "4", "--jobs", "3", "--force", "--discard-scenes"],
    ] {
        let words = [words, vec!["--out", "r"]].concat();
        let Command::Render(a) = parse(&words) else { panic!() };
        let o = render_options(&a).unwrap();
        let step = o.frames.map_or(1, |f| f.step);
        let frames = Some(crate::render::frames::FrameSpec { first: 1001, last: 1010, step });
        let task = crate::render::farm::chunk_task(&a.asset, &o, 4, (1001, 1010), &a.out).unwrap();
        let Command::Render(b) = parse_task(&task, "2") else { panic!() };
        let expected = RenderOptions { frames, chunk: Some((4, Some(2))), ..o.clone() };
        assert_eq!(render_options(&b).unwrap(), expected, "{words:?}");
        assert_eq!((b.asset, b.out), (std::path::absolute("p.usda").unwrap(), std::path::absolute("r").unwrap()));
        assert!(!b.assemble && !b.movie && b.emit_jobs.is_none());
        let task = crate::render::farm::finish_task(&a.asset, &o, 4, (1001, 1010), &a.out, true).unwrap();
        let Command::Render(b) = parse_task(&task, "2") else { panic!() };
        let expected = RenderOptions { frames, chunk: Some((4, None)), force: false, ..o };
        assert_eq!(render_options(&b).unwrap(), expected, "{words:?}");
        assert!(b.assemble && b.movie);
    }
}

#[test]
fn a_batch_farm_task_resolves_to_its_stage_and_clip() {
    use crate::pipeline::batch::{Batch, BatchRun, Stage};
    let batch = Batch { manifest: "clips.json".into(), out: "out".into(), plans: Vec::new() };
    for stage in Stage::ALL {
        let task = crate::pipeline::batch::run::task_command(&batch, Some(stage)).unwrap();
        let Command::Batch(a) = parse_task(&task, "5") else { panic!() };
        assert!(matches!(batch_run(&a).unwrap(), BatchRun::Stage { stage: s, clip: 5 } if s == stage));
        assert_eq!(a.out, std::path::absolute("out").unwrap());
    }
    let task = crate::pipeline::batch::run::task_command(&batch, None).unwrap();
    let Command::Batch(a) = parse_task(&task, "0") else { panic!() };
    assert!(matches!(batch_run(&a).unwrap(), BatchRun::Summary));
}
