//! Golden files: windcap's outputs compared byte for byte with `tests/golden/`.
//!
//! - The end-to-end run: one small synthetic shot through extract, bind (referenced, flattened,
//!   and as glTF), retime, loop, bind again and scatter, each output in `tests/golden/`.
//! - Per stage, from small fixed inputs in `tests/golden/input/` (not from the stage before, so a
//!   change shows where it is made): cluster, skeleton, bind, retime, loop and scatter, each
//!   output in `tests/golden/stages/STAGE/`. (`--distance subspace` has no golden file: its
//!   decompositions (faer) choose their SIMD kernels by the processor, AVX-512 or AVX2, so its
//!   last bits may differ between machines; tests/cli.rs checks that it repeats itself.)
//!
//! windcap's version, which every output records, is written `VERSION` in the golden files. A
//! text file that differs shows its first differing line, a binary one its first differing byte.
//! After a change that is meant, `REGENERATE=1 cargo test --release golden` rewrites them and
//! removes golden files no run writes any more.

use std::path::{Path, PathBuf};

use crate::common::ok;

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Copies the fixed inputs `names` from `tests/golden/input/` into `dir`, so that the command
/// lines the outputs record are the same wherever the run happens.
fn copy_inputs(dir: &Path, names: &[&str]) {
    for name in names {
        let from = golden_dir().join("input").join(name);
        std::fs::copy(&from, dir.join(name)).unwrap_or_else(|e| panic!("golden input {}: {e}", from.display()));
    }
}

/// Runs windcap with `args` in `dir`, which must succeed.
fn run_in(dir: &Path, args: &[&str]) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_windcap"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the windcap binary runs");
    ok(&out);
}

/// The end-to-end run into `dir`: the files it writes, and their golden names.
fn run_pipeline(dir: &Path) -> Vec<(String, PathBuf)> {
    copy_inputs(dir, &["plant.obj", "plant.mtl"]);
    let run = |args: &[&str]| run_in(dir, args);
    run(&["synth", "--out", "s", "--width", "160", "--height", "120", "--frames", "30", "--background-frames", "4"]);
    run(&[
        "extract",
        "s/frames",
        "--background",
        "s/background",
        "--out",
        "extract",
        "--features",
        "40",
        "--lod",
        "2",
        "--start-frame",
        "1001",
    ]);
    let bind = ["bind", "--skeleton", "extract/skeleton.usda", "--mesh", "plant.obj"];
    run(&[&bind[..], &["--out", "plant.usda", "--rigid-parts", "--gltf", "plant.glb"]].concat());
    run(&[&bind[..], &["--out", "plant_flat.usda", "--flatten"]].concat());
    let retime = ["--strength", "1.5", "--mirror", "--speed", "0.8", "--out", "retime.usda"];
    run(&[&["retime", "extract/skeleton.usda"][..], &retime].concat());
    run(&["loop", "extract/skeleton.usda", "--length", "12", "--blend", "3", "--out", "loop.usda"]);
    run(&["bind", "--skeleton", "loop.usda", "--mesh", "plant.obj", "--out", "plant_loop.usda", "--name", "PlantLoop"]);
    run(&["scatter", "plant_loop.usda", "--count", "4", "--area", "2x2", "--out", "patch.usda"]);
    let outputs = [
        "extract/tracks.json",
        "extract/hierarchy.json",
        "extract/skeleton.usda",
        "extract/skeleton.json",
        "extract/report.json",
        "plant.usda",
        "plant_skeleton.usda",
        "plant_skeleton.json",
        "plant.glb",
        "plant_flat.usda",
        "retime.usda",
        "retime.json",
        "loop.usda",
        "loop.json",
        "plant_loop.usda",
        "plant_loop_skeleton.usda",
        "patch.usda",
        "patch.json",
    ];
    outputs.iter().map(|o| (o.replace('/', "_"), dir.join(o))).collect()
}

/// One stage from fixed inputs: its inputs, its command line, the outputs compared.
struct StageRun {
    name: &'static str,
    inputs: &'static [&'static str],
    args: &'static [&'static str],
    outputs: &'static [&'static str],
}

const SKELETON_ASSET: &[&str] = &["skeleton.usda", "skeleton.json"];

const STAGES: &[StageRun] = &[
    StageRun {
        name: "cluster",
        inputs: &["tracks.json"],
        args: &["cluster", "tracks.json", "--out", "out", "--lod", "2"],
        outputs: &["out/hierarchy.json"],
    },
    StageRun {
        name: "skeleton",
        inputs: &["tracks.json", "hierarchy.json"],
        args: &["skeleton", "tracks.json", "--hierarchy", "hierarchy.json", "--out", "out"],
        outputs: &["out/skeleton.usda", "out/skeleton.json", "out/report.json"],
    },
    StageRun {
        name: "bind",
        inputs: &["skeleton.usda", "skeleton.json", "plant.obj", "plant.mtl"],
        args: &[
            "bind",
            "--skeleton",
            "skeleton.usda",
            "--mesh",
            "plant.obj",
            "--out",
            "plant.usda",
            "--gltf",
            "plant.glb",
        ],
        outputs: &["plant.usda", "plant.glb"],
    },
    StageRun {
        name: "retime",
        inputs: SKELETON_ASSET,
        args: &["retime", "skeleton.usda", "--strength", "0.5", "--speed", "1.25", "--out", "retime.usda"],
        outputs: &["retime.usda", "retime.json"],
    },
    StageRun {
        name: "loop",
        inputs: SKELETON_ASSET,
        args: &["loop", "skeleton.usda", "--length", "16", "--blend", "4", "--out", "loop.usda"],
        outputs: &["loop.usda", "loop.json"],
    },
    StageRun {
        name: "scatter",
        inputs: &["plant_loop.usda", "loop.usda", "loop.json"],
        args: &["scatter", "plant_loop.usda", "--count", "6", "--area", "3x2", "--seed", "11", "--out", "patch.usda"],
        outputs: &["patch.usda", "patch.json"],
    },
];

/// The stage `s` run into `dir`: the files it writes, and their golden names.
fn run_stage(s: &StageRun, dir: &Path) -> Vec<(String, PathBuf)> {
    copy_inputs(dir, s.inputs);
    run_in(dir, s.args);
    s.outputs.iter().map(|o| (format!("stages/{}/{}", s.name, o.rsplit('/').next().unwrap()), dir.join(o))).collect()
}

/// `bytes` with windcap's version, where its provenance records it, written `VERSION`.
fn without_version(bytes: &[u8]) -> Vec<u8> {
    let Ok(text) = std::str::from_utf8(bytes) else { return bytes.to_vec() };
    let v = env!("CARGO_PKG_VERSION");
    text.replace(&format!("{{\"windcap\":\"{v}\""), "{\"windcap\":\"VERSION\"")
        .replace(&format!("string version = \"{v}\""), "string version = \"VERSION\"")
        .into_bytes()
}

/// Where `golden` and `now` first differ: a line for text, a byte offset for binary files.
fn first_difference(golden: &[u8], now: &[u8]) -> String {
    match (std::str::from_utf8(golden), std::str::from_utf8(now)) {
        (Ok(a), Ok(b)) => {
            let (mut la, mut lb) = (a.lines(), b.lines());
            for n in 1.. {
                match (la.next(), lb.next()) {
                    (Some(x), Some(y)) if x == y => continue,
                    (x, y) => {
                        let cut =
                            |s: Option<&str>| s.map_or("(end of file)".to_string(), |s| s.chars().take(160).collect());
                        return format!("line {n}:\n  golden: {}\n  now:    {}", cut(x), cut(y));
                    }
                }
            }
            unreachable!()
        }
        _ => {
            let at = golden.iter().zip(now).position(|(a, b)| a != b).unwrap_or(golden.len().min(now.len()));
            let byte = |b: &[u8]| b.get(at).map_or("end of file".to_string(), |x| format!("0x{x:02x}"));
            format!(
                "byte {at} of {} (golden) and {} (now): golden {}, now {}",
                golden.len(),
                now.len(),
                byte(golden),
                byte(now)
            )
        }
    }
}

/// Every file under `dir` but the inputs, relative to it.
fn golden_files(dir: &Path, under: &Path, found: &mut Vec<String>) {
    for entry in std::fs::read_dir(under).unwrap() {
        let path = entry.unwrap().path();
        let rel = path.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/");
        if rel == "input" {
            continue;
        }
        match path.is_dir() {
            true => golden_files(dir, &path, found),
            false => found.push(rel),
        }
    }
}

#[test]
fn every_output_matches_its_golden_file() {
    let regenerate = std::env::var_os("REGENERATE").is_some_and(|v| v == "1");
    let runs: Vec<tempfile::TempDir> = (0..=STAGES.len()).map(|_| tempfile::tempdir().unwrap()).collect();
    let mut written = run_pipeline(runs[0].path());
    for (s, dir) in STAGES.iter().zip(&runs[1..]) {
        written.extend(run_stage(s, dir.path()));
    }
    let mut failures = Vec::new();
    for (name, file) in &written {
        let now = std::fs::read(file).unwrap_or_else(|e| panic!("{name}: {} was not written: {e}", file.display()));
        let now = without_version(&now);
        let golden_path = golden_dir().join(name);
        if regenerate {
            std::fs::create_dir_all(golden_path.parent().unwrap()).unwrap();
            std::fs::write(&golden_path, &now).unwrap();
            continue;
        }
        let golden = std::fs::read(&golden_path)
            .unwrap_or_else(|e| panic!("{}: {e}; write it with REGENERATE=1", golden_path.display()));
        if golden != now {
            failures.push(format!(
                "{name} differs from {} at {}",
                golden_path.display(),
                first_difference(&golden, &now)
            ));
        }
    }
    let mut present = Vec::new();
    golden_files(&golden_dir(), &golden_dir(), &mut present);
    let stale: Vec<&String> = present.iter().filter(|p| !written.iter().any(|(n, _)| n == *p)).collect();
    if regenerate {
        for p in &stale {
            std::fs::remove_file(golden_dir().join(p)).unwrap();
        }
    } else if !stale.is_empty() {
        failures.push(format!("golden files no run writes: {stale:?} (REGENERATE=1 removes them)"));
    }
    assert!(failures.is_empty(), "{}\n(rewrite with REGENERATE=1 where the change is meant)", failures.join("\n"));
}

#[test]
fn a_binary_difference_names_its_first_byte_and_a_text_one_its_line() {
    assert_eq!(first_difference(b"a\nb\n", b"a\nc\n"), "line 2:\n  golden: b\n  now:    c");
    assert_eq!(
        first_difference(&[0xff, 1, 2, 3], &[0xff, 1, 9]),
        "byte 2 of 4 (golden) and 3 (now): golden 0x02, now 0x09"
    );
    let v = env!("CARGO_PKG_VERSION");
    let json = format!("{{\"windcap\":\"{v}\",\"arguments\":[]}}");
    assert_eq!(without_version(json.as_bytes()), b"{\"windcap\":\"VERSION\",\"arguments\":[]}");
}
