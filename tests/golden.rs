//! Golden files: one small fixed input run through extract, bind (referenced, flattened, and as
//! glTF), retime, loop, bind again and scatter by the binary, and every `.usda`, `.json` and
//! `.glb` it writes compared byte for byte with
//! `tests/golden/`. A change to an output shows as a diff of those files in review; after a
//! change that is meant, rewrite them with `REGENERATE=1 cargo test --release golden`.

use std::path::{Path, PathBuf};

use crate::common::ok;

/// The files compared, as written under the run's folder.
const OUTPUTS: &[&str] = &[
    "extract/tracks.json",
    "extract/hierarchy.json",
    "extract/skeleton.usda",
    "extract/skeleton.json",
    "extract/report.json",
    "plant.usda",
    "plant.glb",
    "plant_flat.usda",
    "retime.usda",
    "retime.json",
    "loop.usda",
    "loop.json",
    "plant_loop.usda",
    "patch.usda",
    "patch.json",
];

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Runs the fixed pipeline into `dir` (every path relative to it, as the outputs record them).
fn run_pipeline(dir: &Path) {
    // The mesh is copied in, so that the command lines the outputs record are the same wherever
    // the run happens.
    for f in ["plant.obj", "plant.mtl"] {
        let from = golden_dir().join("input").join(f);
        if from.is_file() {
            std::fs::copy(&from, dir.join(f)).unwrap();
        }
    }
    let input = PathBuf::from("plant.obj");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_windcap"))
            .args(args)
            .current_dir(dir)
            .output()
            .expect("the windcap binary runs");
        ok(&out);
    };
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
    let mesh = input.to_str().unwrap();
    run(&[
        "bind",
        "--skeleton",
        "extract/skeleton.usda",
        "--mesh",
        mesh,
        "--out",
        "plant.usda",
        "--rigid-parts",
        "--gltf",
        "plant.glb",
    ]);
    run(&["bind", "--skeleton", "extract/skeleton.usda", "--mesh", mesh, "--out", "plant_flat.usda", "--flatten"]);
    run(&[
        "retime",
        "extract/skeleton.usda",
        "--strength",
        "1.5",
        "--mirror",
        "--speed",
        "0.8",
        "--out",
        "retime.usda",
    ]);
    run(&["loop", "extract/skeleton.usda", "--length", "12", "--blend", "3", "--out", "loop.usda"]);
    run(&["bind", "--skeleton", "loop.usda", "--mesh", mesh, "--out", "plant_loop.usda", "--name", "PlantLoop"]);
    run(&["scatter", "plant_loop.usda", "--count", "4", "--area", "2x2", "--out", "patch.usda"]);
}

/// The first line at which `a` and `b` differ, for the failure message.
fn first_difference(a: &str, b: &str) -> String {
    let (mut la, mut lb) = (a.lines(), b.lines());
    for n in 1.. {
        match (la.next(), lb.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (x, y) => {
                let cut = |s: Option<&str>| s.map_or("(end of file)".to_string(), |s| s.chars().take(160).collect());
                return format!("line {n}:\n  golden: {}\n  now:    {}", cut(x), cut(y));
            }
        }
    }
    unreachable!()
}

#[test]
fn every_output_matches_its_golden_file() {
    let dir = tempfile::tempdir().unwrap();
    run_pipeline(dir.path());
    let regenerate = std::env::var_os("REGENERATE").is_some_and(|v| v == "1");
    let mut failures = Vec::new();
    for name in OUTPUTS {
        let now = std::fs::read(dir.path().join(name)).unwrap_or_else(|e| panic!("{name} was not written: {e}"));
        let golden_path = golden_dir().join(name.replace('/', "_"));
        if regenerate {
            std::fs::write(&golden_path, &now).unwrap();
            continue;
        }
        let golden = std::fs::read(&golden_path)
            .unwrap_or_else(|e| panic!("{}: {e}; write it with REGENERATE=1", golden_path.display()));
        if golden != now {
            let diff = first_difference(&String::from_utf8_lossy(&golden), &String::from_utf8_lossy(&now));
            failures.push(format!("{name} differs from {} at {diff}", golden_path.display()));
        }
    }
    assert!(failures.is_empty(), "{}\n(rewrite with REGENERATE=1 where the change is meant)", failures.join("\n"));
}
