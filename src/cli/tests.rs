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

/// A `### \`windcap NAME\`` section of the README (or the footage options', named `footage`):
/// its flag table's rows, each split into its cells (an escaped `\|` read as `/`), and its text.
struct ReadmeSection {
    name: String,
    rows: Vec<Vec<String>>,
    text: String,
}

fn readme_sections() -> Vec<ReadmeSection> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let mut out = Vec::new();
    for section in readme.split("\n### ").skip(1) {
        let title = section.lines().next().unwrap();
        let name = match title.strip_prefix("`windcap ").and_then(|t| t.strip_suffix('`')) {
            Some(name) => name.to_string(),
            None if title == "Footage options" => "footage".to_string(),
            None => continue,
        };
        let rows = (section.lines().filter(|l| l.starts_with("| `--")))
            .map(|l| l.replace("\\|", "/").split('|').map(str::trim).skip(1).map(str::to_string).collect())
            .collect();
        out.push(ReadmeSection { name, rows, text: section.replace('\n', " ") });
    }
    out
}

/// The flags each section of the README names in its table's first column, with the sections
/// a "Takes every flag of" line includes and the flags it leaves out.
fn readme_flags() -> std::collections::BTreeMap<String, std::collections::BTreeSet<String>> {
    use std::collections::{BTreeMap, BTreeSet};
    let flags_in = |text: &str| -> BTreeSet<String> {
        text.split('`')
            .filter_map(|w| w.strip_prefix("--"))
            .map(|w| w.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-')).next().unwrap().to_string())
            .map(|w| format!("--{w}"))
            .collect()
    };
    let mut tables = BTreeMap::new();
    let mut takes = Vec::new();
    for section in readme_sections() {
        let own: BTreeSet<String> = section.rows.iter().flat_map(|cells| flags_in(&cells[0])).collect();
        let body = &section.text;
        if let Some(at) = body.find("Takes every flag of ") {
            let line = &body[at..at + body[at..].find(").").unwrap()];
            let (of, but) = line.split_once("(but ").unwrap();
            let of: Vec<String> =
                of.split("`windcap ").skip(1).map(|w| w[..w.find('`').unwrap()].to_string()).collect();
            takes.push((section.name.clone(), of, flags_in(but)));
        }
        tables.insert(section.name, own);
    }
    for (name, of, but) in takes {
        let mut all: BTreeSet<String> = of.iter().flat_map(|o| tables[o].clone()).collect();
        all.retain(|f| !but.contains(f));
        tables.get_mut(&name).unwrap().extend(all);
    }
    tables
}

#[test]
fn the_readme_tables_every_flag_of_every_subcommand_and_no_other() {
    let tables = readme_flags();
    let cli = args::Cli::command();
    for sub in cli.get_subcommands() {
        let name = sub.get_name();
        let flags: std::collections::BTreeSet<String> = sub
            .get_arguments()
            .filter_map(|a| a.get_long())
            .filter(|l| !["help", "json"].contains(l))
            .map(|l| format!("--{l}"))
            .collect();
        let mut documented = tables.get(name).cloned().unwrap_or_else(|| panic!("no README section for {name}"));
        // The footage options belong to every subcommand that reads a clip.
        if flags.contains("--deinterlace") {
            documented.extend(tables["footage"].clone());
        }
        let missing: Vec<_> = flags.difference(&documented).collect();
        let extra: Vec<_> = documented.difference(&flags).collect();
        assert!(missing.is_empty() && extra.is_empty(), "{name}: not in the README {missing:?}; not a flag {extra:?}");
    }
}

#[test]
fn the_readme_tables_give_the_defaults_clap_has() {
    let cli = args::Cli::command();
    let mut checked = 0;
    for section in readme_sections().into_iter().filter(|s| s.name != "footage") {
        let name = &section.name;
        let sub = cli.find_subcommand(name).unwrap();
        for cells in &section.rows {
            let ticked =
                |cell: &str| -> Vec<String> { cell.split('`').skip(1).step_by(2).map(str::to_string).collect() };
            let (flags, defaults) = (ticked(&cells[0]), ticked(&cells[1]));
            let values_only = cells[1].split(", ").all(|v| v.len() > 1 && v.starts_with('`') && v.ends_with('`'));
            if !values_only || defaults.len() != flags.len() {
                continue;
            }
            for (flag, default) in flags.iter().zip(&defaults) {
                let long = flag.trim_start_matches("--").split(' ').next().unwrap();
                let arg = sub.get_arguments().find(|a| a.get_long() == Some(long)).unwrap();
                let clap: Vec<String> =
                    arg.get_default_values().iter().map(|v| v.to_string_lossy().into_owned()).collect();
                assert_eq!(clap, std::slice::from_ref(default), "{name} {flag}");
                checked += 1;
            }
        }
    }
    assert!(checked >= 60, "{checked} defaults checked");
}
