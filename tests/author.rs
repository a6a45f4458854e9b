//! Motion authoring through the binary: loops, retimes and patches of a short clip's plant,
//! what they write and how they refuse what cannot be done.

use std::path::Path;

use crate::common::{ok, small_skeleton, stderr, windcap};

fn refused(out: &std::process::Output, code: i32, says: &str) {
    assert_eq!(out.status.code(), Some(code), "{}", stderr(out));
    assert!(stderr(out).contains(says), "expected '{says}' in: {}", stderr(out));
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn loop_retime_and_scatter_a_short_clip_and_refuse_what_cannot_be_done() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    small_skeleton(dir.path(), 30, &["--start-frame", "1001"]);
    // The 8-frame clip makes a 4-frame loop with a 2-frame blend, repeated twice.
    ok(&windcap(&[
        "loop",
        &d("k/skeleton.usda"),
        "--length",
        "4",
        "--tolerance",
        "0",
        "--blend",
        "2",
        "--out",
        &d("l/loop.usda"),
    ]));
    let l = json(&dir.path().join("l/loop.json"));
    assert_eq!(l["frames"], 4);
    assert_eq!(l["cycle"]["repeats"], 2);
    assert_eq!(l["cycle"]["blend_frames"], 2);
    let usda = std::fs::read_to_string(dir.path().join("l/loop.usda")).unwrap();
    assert!(usda.contains("endTimeCode = 1008") && usda.contains("1008: ["));
    refused(&windcap(&["loop", &d("l/loop.usda"), "--length", "4", "--out", &d("l/again.usda")]), 3, "already a loop");
    refused(&windcap(&["loop", &d("k/skeleton.usda"), "--length", "20", "--out", &d("l/x.usda")]), 3, "the clip has 8");
    refused(&windcap(&["loop", &d("k/skeleton.usda"), "--length", "4", "--out", &d("l/x.txt")]), 3, ".usda");
    assert!(!dir.path().join("l/x.usda").exists() && !dir.path().join("l/x.json").exists());

    // Retiming a loop keeps it a loop; a speed of 0 or a negative strength is refused.
    ok(&windcap(&["retime", &d("l/loop.usda"), "--speed", "2", "--mirror", "--out", &d("r/fast.usda")]));
    let r = json(&dir.path().join("r/fast.json"));
    assert_eq!(r["frames"], 2);
    assert!(r["cycle"].is_object());
    refused(&windcap(&["retime", &d("l/loop.usda"), "--speed", "0", "--out", &d("r/x.usda")]), 3, "--speed");
    refused(&windcap(&["retime", &d("l/loop.usda"), "--strength=-1", "--out", &d("r/x.usda")]), 3, "--strength");

    ok(&windcap(&["synth-mesh", "--out", &d("m"), "--triangles", "2000", "--levels", "3"]));
    ok(&windcap(&["bind", "--skeleton", &d("l/loop.usda"), "--mesh", &d("m/shrub.glb"), "--out", &d("b/plant.usda")]));
    ok(&windcap(&["scatter", &d("b/plant.usda"), "--count", "5", "--area", "2x2", "--out", &d("p/patch.usda")]));
    let p = json(&dir.path().join("p/patch.json"));
    assert_eq!(p["instances"].as_array().unwrap().len(), 5);
    assert_eq!(p["frames"], 4);
    for i in p["instances"].as_array().unwrap() {
        assert!(i["time_offset"].as_u64().unwrap() < 4);
    }
    refused(
        &windcap(&[
            "scatter",
            &d("b/plant.usda"),
            "--count",
            "500",
            "--area",
            "1x1",
            "--spacing",
            "0.2",
            "--out",
            &d("p/x.usda"),
        ]),
        3,
        "plants fit",
    );
    refused(&windcap(&["scatter", &d("b/plant.usda"), "--frames", "9", "--out", &d("p/x.usda")]), 3, "--repeats 3");
    refused(&windcap(&["scatter", &d("m/shrub.usda"), "--out", &d("p/x.usda")]), 3, "customData");
    refused(&windcap(&["scatter", &d("b/plant.usda"), "--area", "2by2", "--out", &d("p/x.usda")]), 2, "AxB");
    assert!(!dir.path().join("p/x.usda").exists());
}

#[test]
fn max_joints_coarsens_the_cut_until_the_skeleton_fits() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    small_skeleton(dir.path(), 30, &[]);
    let full = json(&dir.path().join("k/skeleton.json"));
    let joints = full["joints"].as_array().unwrap().len();
    assert_eq!(full["groups"], 3);
    // Two groups make the smallest skeleton: a trunk, two branches and their tips.
    let args = |n: usize, out: &str| {
        windcap(&[
            "skeleton",
            &d("t/tracks.json"),
            "--hierarchy",
            &d("c/hierarchy.json"),
            "--max-joints",
            &n.to_string(),
            "--out",
            &d(out),
        ])
    };
    ok(&args(joints, "a"));
    assert_eq!(json(&dir.path().join("a/skeleton.json"))["groups"], 3);
    ok(&args(joints - 1, "b"));
    let b = json(&dir.path().join("b/skeleton.json"));
    assert_eq!(b["groups"], 2);
    // Two groups: a trunk, two branches and their tips (5 joints, of the three groups' 8).
    assert_eq!((b["joints"].as_array().unwrap().len(), joints), (5, 8));
    refused(&args(4, "c"), 3, "--max-joints");
}
