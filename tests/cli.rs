//! The command line: subcommands run end to end, exit codes tell failures apart.

use crate::common::{small_skeleton, stderr, windcap};

#[test]
fn synth_then_mask_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let synth = dir.path().join("synth");
    let s = synth.to_str().unwrap();
    let out = windcap(&[
        "synth",
        "--out",
        s,
        "--width",
        "128",
        "--height",
        "96",
        "--frames",
        "5",
        "--background-frames",
        "4",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let masks = dir.path().join("masks");
    let out = windcap(&[
        "mask",
        &format!("{s}/frames/frame.%04d.png"),
        "--frames",
        "1-3",
        "--background",
        &format!("{s}/background"),
        "--out",
        masks.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let written: Vec<_> = std::fs::read_dir(masks.join("masks")).unwrap().collect();
    assert_eq!(written.len(), 3);
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(masks.join("mask.json")).unwrap()).unwrap();
    assert_eq!(report["names"], serde_json::json!(["frame.0001", "frame.0002", "frame.0003"]));
}

#[test]
fn demo_runs_every_stage_so_far() {
    let dir = tempfile::tempdir().unwrap();
    let out = windcap(&["demo", "--out", dir.path().to_str().unwrap(), "--frames", "6"]);
    assert!(out.status.success(), "{}", stderr(&out));
    for p in [
        "synth/truth.json",
        "synth/frames/frame.0005.png",
        "masks/frame.1006.png",
        "masked/frame.1001.png",
        "mask.json",
        "tracks.json",
        "hierarchy.json",
        "dendrogram.svg",
        "groups.png",
        "skeleton.usda",
        "skeleton.json",
        "skeleton.png",
        "target/shrub.glb",
        "plant_anim.usda",
        "plant_anim.glb",
        "plant_anim_skeleton.usda",
        "plant_anim_skeleton.json",
        "plant_anim_retarget.png",
        "renders/contact_sheet.png",
        "renders/frame.1001.exr",
        "loop.usda",
        "loop.json",
        "plant_loop.usda",
        "plant_loop.glb",
        "patch.usda",
        "patch.json",
        "renders_patch/contact_sheet.png",
    ] {
        assert!(dir.path().join(p).is_file(), "demo should write {p}");
    }
    // What the files hold: each stage's output made from the one before, as the demo promises.
    let json = |p: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.path().join(p)).unwrap()).unwrap_or_else(|e| panic!("{p}: {e}"))
    };
    let text = |p: &str| std::fs::read_to_string(dir.path().join(p)).unwrap();
    assert_eq!(json("mask.json")["frames"], 6);
    let tracks = json("tracks.json");
    assert_eq!(tracks["frames"], 6);
    let hierarchy = json("hierarchy.json");
    let groups: Vec<u64> =
        hierarchy["cuts"].as_array().unwrap().iter().map(|c| c["groups"].as_u64().unwrap()).collect();
    assert!(groups.contains(&3) && groups.contains(&6), "levels of detail of 3 and 6 groups: {groups:?}");
    let skeleton = json("skeleton.json");
    assert_eq!((skeleton["start_time_code"].as_i64(), skeleton["frames"].as_u64()), (Some(1001), Some(6)));
    assert_eq!(skeleton["levels_of_detail"].as_array().map(Vec::len), Some(groups.len() - 1));
    let usda = text("skeleton.usda");
    assert!(usda.contains("startTimeCode = 1001") && usda.contains("endTimeCode = 1006"), "the studio frame range");
    let plant = text("plant_anim.usda");
    // The plant's own skeleton, retargeted onto its branches in its own space: an asset beside it,
    // with no transform of its own.
    let own = text("plant_anim_skeleton.usda");
    assert!(own.contains("def Skeleton") && !own.contains("xformOp:transform"), "the plant's joints in its space");
    assert!(plant.contains("string windcapSkeleton = \"plant_anim_skeleton.usda\""));
    assert!(plant.contains("@plant_anim_skeleton.usda@"), "the plant refers to its own skeleton");
    let glb = std::fs::read(dir.path().join("plant_anim.glb")).unwrap();
    assert_eq!(&glb[..4], b"glTF");
    let cycle = &json("loop.json")["cycle"];
    assert_eq!(cycle["repeats"], 2, "{cycle}");
    assert!(
        text("plant_loop.usda").contains("string windcapSkeleton = \"plant_loop_skeleton.usda\""),
        "the loop's plant records its own skeleton"
    );
    let own_cycle = &json("plant_loop_skeleton.json")["cycle"];
    for k in ["repeats", "source_first_frame", "blend_frames"] {
        assert_eq!(own_cycle[k], cycle[k], "retargeted from the loop, a loop itself: {k}");
    }
    let patch = json("patch.json");
    assert_eq!(patch["instances"].as_array().map(Vec::len), Some(16));
    assert_eq!(patch["plant"], "plant_loop.usda");
    // The rendered frame shows the plant: some pixels covered, not all.
    let (w, h, rgba) = windcap::footage::read_rgba_exr(&dir.path().join("renders/frame.1001.exr")).unwrap();
    let covered = rgba.iter().filter(|p| p[3] > 0.5).count();
    assert!((w, h) == (320, 240) && covered > 100 && covered < w * h / 2, "{covered} of {} pixels covered", w * h);
}

#[test]
fn bad_input_exits_3_with_the_file_named_and_usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nothing-here");
    let out =
        windcap(&["mask", missing.to_str().unwrap(), "--background", "median", "--out", dir.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("nothing-here"), "{}", stderr(&out));
    let out = windcap(&["synth", "--out", dir.path().to_str().unwrap(), "--terminals", "0"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("--terminals"), "{}", stderr(&out));
    let out = windcap(&["mask", "x", "--frames", "9-3", "--background", "median", "--out", "o"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("ends before it starts"), "{}", stderr(&out));
}

#[test]
fn skeleton_refuses_mismatched_and_single_group_hierarchies_and_unwritable_folders() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    let ok = |out: &std::process::Output| assert!(out.status.success(), "{}", stderr(out));
    small_skeleton(dir.path(), 20, &[]);
    let usda = std::fs::read_to_string(dir.path().join("k/skeleton.usda")).unwrap();
    assert!(usda.starts_with("#usda 1.0\n") && usda.contains("def SkelRoot \"Plant\""));
    // The same command gives the same bytes (its outputs record the command line).
    let same_bytes = |a: &str, b: &str, files: &[&str]| {
        for f in files {
            let same = std::fs::read(dir.path().join(a).join(f)).unwrap()
                == std::fs::read(dir.path().join(b).join(f)).unwrap();
            assert!(same, "{f} differs between two runs of one command");
        }
    };
    std::fs::rename(dir.path().join("k"), dir.path().join("first")).unwrap();
    ok(&windcap(&["skeleton", &d("t/tracks.json"), "--hierarchy", &d("c/hierarchy.json"), "--out", &d("k")]));
    same_bytes("k", "first", &["skeleton.usda", "skeleton.json", "skeleton.png"]);

    // Binding a target plant: the same inputs give the same bytes too.
    ok(&windcap(&["synth-mesh", "--out", &d("m"), "--triangles", "2000", "--levels", "2"]));
    for run in 0..2 {
        if run == 1 {
            std::fs::rename(dir.path().join("b1"), dir.path().join("b_first")).unwrap();
        }
        ok(&windcap(&[
            "bind",
            "--skeleton",
            &d("k/skeleton.usda"),
            "--mesh",
            &d("m/shrub.glb"),
            "--out",
            &d("b1/p.usda"),
            "--gltf",
            &d("b1/p.glb"),
            "--rigid-parts",
        ]));
    }
    same_bytes("b1", "b_first", &["p.usda", "p.glb"]);
    // A mesh that is not there is bad input, named.
    let out = windcap(&[
        "bind",
        "--skeleton",
        &d("k/skeleton.usda"),
        "--mesh",
        &d("m/nothing.glb"),
        "--out",
        &d("b5/p.usda"),
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("nothing.glb"), "{}", stderr(&out));
    let out =
        windcap(&["bind", "--skeleton", &d("k/skeleton.usda"), "--mesh", &d("m/shrub.glb"), "--out", &d("b3/p.txt")]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains(".usda"), "{}", stderr(&out));
    let out =
        windcap(&["bind", "--skeleton", &d("s/truth.json"), "--mesh", &d("m/shrub.glb"), "--out", &d("b4/p.usda")]);
    assert_ne!(out.status.code(), Some(0));
    assert!(stderr(&out).contains("truth.json: not a skeleton asset"), "{}", stderr(&out));
    std::fs::copy(dir.path().join("s/truth.json"), dir.path().join("s/truth.usda")).unwrap();
    let out =
        windcap(&["bind", "--skeleton", &d("s/truth.usda"), "--mesh", &d("m/shrub.glb"), "--out", &d("b4/p.usda")]);
    assert!(stderr(&out).contains("truth.usda: not a readable USD stage"), "{}", stderr(&out));

    // A hierarchy of other features.
    let h = std::fs::read_to_string(dir.path().join("c/hierarchy.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&h).unwrap();
    v["features"][0] = serde_json::json!(999_999);
    std::fs::write(dir.path().join("other.json"), v.to_string()).unwrap();
    let out = windcap(&["skeleton", &d("t/tracks.json"), "--hierarchy", &d("other.json"), "--out", &d("k2")]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("does not match tracks.json") && stderr(&out).contains("999999"), "{}", stderr(&out));

    // A single group has nothing to branch.
    ok(&windcap(&["cluster", &d("t/tracks.json"), "--out", &d("c1"), "--groups", "1"]));
    let out = windcap(&["skeleton", &d("t/tracks.json"), "--hierarchy", &d("c1/hierarchy.json"), "--out", &d("k3")]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("at least 2 groups"), "{}", stderr(&out));

    // A plane edit naming no joint (here with a space and a non-ASCII letter).
    std::fs::write(
        dir.path().join("edits.json"),
        r#"{"format": "windcap-plane-edits", "version": 1, "frame": 0, "edits": [{"joint": "trunk/é b", "angle_deg": 10}]}"#,
    )
    .unwrap();
    let out = windcap(&[
        "skeleton",
        &d("t/tracks.json"),
        "--hierarchy",
        &d("c/hierarchy.json"),
        "--out",
        &d("k4"),
        "--plane-edits",
        &d("edits.json"),
    ]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("trunk/é b") && stderr(&out).contains("the joints are trunk"), "{}", stderr(&out));

    // An output folder that cannot be made: a file stands where it would go.
    std::fs::write(dir.path().join("blocker"), "").unwrap();
    let out =
        windcap(&["skeleton", &d("t/tracks.json"), "--hierarchy", &d("c/hierarchy.json"), "--out", &d("blocker/k")]);
    assert_eq!(out.status.code(), Some(5), "{}", stderr(&out));
    assert!(stderr(&out).contains("blocker"), "{}", stderr(&out));
    // Nothing half-written is left beside a finished file either.
    let leftovers: Vec<_> = std::fs::read_dir(dir.path().join("k"))
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn mask_needs_no_background_and_refuses_a_matte_beside_one() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("s");
    let s = shot.to_str().unwrap();
    let out = windcap(&["synth", "--out", s, "--width", "96", "--height", "72", "--frames", "4"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let frames = format!("{s}/frames");
    let seg = dir.path().join("seg");
    let out = windcap(&["mask", &frames, "--out", seg.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(seg.join("mask.json")).unwrap()).unwrap();
    assert_eq!(report["background"], "segment");
    let both = ["mask", &frames, "--background", "median", "--matte", &format!("{s}/coverage"), "--out", s];
    let out = windcap(&both);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--matte") && stderr(&out).contains("--background"), "{}", stderr(&out));
}
