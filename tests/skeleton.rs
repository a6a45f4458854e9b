//! Skeleton: on the default synthetic shot, terminal joints follow the true branches and the
//! alpha fit steadies the branch lengths; bad hierarchies are refused.

use windcap::cluster::hierarchy::ClusterOptions;
use windcap::footage::{Clip, OpenOptions};
use windcap::mask::Background;
use windcap::pipeline::extract::cluster_tracks;
use windcap::skeleton::JointKind;
use windcap::skeleton::topology::NodeKind;
use windcap::skeleton::{Depth, Rig, SkeletonOptions, build_skeleton, summed_length_deviation};
use windcap::synth::raster::apply;
use windcap::synth::{Shot, SynthOptions, Take, write_synth};
use windcap::track::{TrackOptions, track_clip};

#[test]
fn default_shot_terminal_joints_follow_their_branches_and_alpha_steadies_lengths() {
    let dir = tempfile::tempdir().unwrap();
    let scene: Shot = write_synth(&SynthOptions::default(), dir.path()).unwrap();
    let clip = Clip::open(&dir.path().join("frames"), &OpenOptions::default()).unwrap();
    let bg = Background::Clip(Clip::open(&dir.path().join("background"), &OpenOptions::default()).unwrap());
    let tracks = track_clip(&clip, &bg, &TrackOptions::default()).unwrap();
    let h = cluster_tracks(&tracks, &ClusterOptions::default()).unwrap();
    let s = build_skeleton(&tracks, &h, &h.cuts[0], &SkeletonOptions::default()).unwrap();
    let paper_options = SkeletonOptions { rig: Rig::Paper, ..SkeletonOptions::default() };
    let paper = build_skeleton(&tracks, &h, &h.cuts[0], &paper_options).unwrap();

    // Majority mapping: each true branch goes to the terminal group holding most of the
    // features on its leaves at frame 0; a group stands for the branches mapped to it.
    let ids = scene.render(0, Take::Plant, false).leaf_ids;
    let w = scene.options.width;
    let by_id: std::collections::HashMap<usize, &windcap::track::Track> =
        tracks.features.iter().map(|t| (t.id, t)).collect();
    let mut votes: std::collections::BTreeMap<usize, std::collections::BTreeMap<usize, usize>> = Default::default();
    for (node, n) in s.nodes.iter().enumerate() {
        let NodeKind::Terminal { features, .. } = &n.kind else { continue };
        for &f in features {
            let [x, y] = by_id[&h.features[f]].positions[0].unwrap();
            let leaf = ids[y.round() as usize * w + x.round() as usize];
            if leaf >= 0 {
                *votes.entry(scene.plant.leaves[leaf as usize].terminal).or_default().entry(node).or_default() += 1;
            }
        }
    }
    let tip_errors = |s: &windcap::skeleton::SkeletonFit| {
        let mut errors = Vec::new();
        for (node, n) in s.nodes.iter().enumerate() {
            if !matches!(n.kind, NodeKind::Terminal { .. }) {
                continue;
            }
            let branches: Vec<usize> = votes
                .iter()
                .filter(|(_, v)| {
                    v.iter().max_by_key(|(g, c)| (**c, std::cmp::Reverse(**g))).map(|(g, _)| *g) == Some(node)
                })
                .map(|(b, _)| *b)
                .collect();
            let leaves: Vec<usize> =
                (0..scene.plant.leaves.len()).filter(|&l| branches.contains(&scene.plant.leaves[l].terminal)).collect();
            if leaves.is_empty() {
                continue;
            }
            // The features sit on the leaves in view, so the group's centre is offset from the
            // centroid of all its branches' leaves; what must match is how both move: the
            // displacement from frame 0.
            let centroid = |t: usize| {
                leaves.iter().fold(nalgebra::Vector2::zeros(), |acc, &l| {
                    let (x, y) = apply(&scene.image_from_leaf(l, t), scene.plant.leaves[l].length_m / 2.0, 0.0);
                    acc + nalgebra::Vector2::new(x, y) / leaves.len() as f64
                })
            };
            let (c0, p0) = (centroid(0), s.fitted_px[node][0].xy());
            for t in 1..tracks.frames {
                let moved = s.fitted_px[node][t].xy() - p0;
                errors.push((moved - (centroid(t) - c0)).norm());
            }
            println!("group node {node}: true branches {branches:?}, offset at frame 0 {:.1} px", (p0 - c0).norm());
        }
        errors.sort_by(f64::total_cmp);
        errors
    };
    // The paper's tips sit at their groups' centroids; the fitted rig's are carried rigidly by
    // their branches, which a group of two true branches does not quite follow.
    for (rig, fit, most) in [("paper", &paper, 3.0), ("fitted", &s, 3.5)] {
        let errors = tip_errors(fit);
        let median = errors[errors.len() / 2];
        println!(
            "--rig {rig}: terminal joints' motion against that of their true branches' leaf centroid: median {median:.2} px, max {:.2} px",
            errors[errors.len() - 1]
        );
        assert!(median <= most, "--rig {rig}: median {median} px");
    }

    // The shifting coefficient, in the image plane (the paper's section 4.2) and in 3D.
    for depth in [Depth::Plane, Depth::Auto] {
        let o = SkeletonOptions { depth, ..paper_options.clone() };
        let fitted = build_skeleton(&tracks, &h, &h.cuts[0], &o).unwrap();
        let plain =
            build_skeleton(&tracks, &h, &h.cuts[0], &SkeletonOptions { fit_alpha: false, ..o.clone() }).unwrap();
        let (with, without) = (summed_length_deviation(&fitted), summed_length_deviation(&plain));
        let alphas: Vec<String> = fitted.alphas.iter().flatten().map(|a| format!("{a:.3}")).collect();
        println!(
            "--depth {depth:?}: alphas {}; summed branch-length deviation {with:.2} px fitted, {without:.2} px with alpha = 0",
            alphas.join(", ")
        );
        assert!(fitted.alphas.iter().flatten().all(|a| (0.0..=1.0).contains(a)));
        match depth {
            Depth::Plane => assert!(with < 0.97 * without, "{with} against {without}"),
            Depth::Auto => assert!(with <= without + 1e-9, "{with} against {without}"),
        }
    }

    // Every branch keeps its length at every frame, and both sides of the image plane are used.
    let a = &s.animation;
    for (k, j) in a.joints.iter().enumerate() {
        for child in (0..a.joints.len()).filter(|&c| a.joints[c].parent == Some(k)) {
            for t in 0..tracks.frames {
                let d = (a.world[t][child].translation - a.world[t][k].translation).norm();
                assert!((d - j.length).abs() <= 1e-9 * j.length, "{} frame {t}", j.name);
            }
        }
    }
    let depths: Vec<f64> = a
        .joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.kind == JointKind::Tip)
        .map(|(k, _)| a.world[0][k].translation.z)
        .collect();
    assert!(depths.iter().any(|&z| z > 0.0) && depths.iter().any(|&z| z < 0.0), "{depths:?}");
    let flat =
        build_skeleton(&tracks, &h, &h.cuts[0], &SkeletonOptions { depth: Depth::Plane, ..SkeletonOptions::default() })
            .unwrap();
    assert!(flat.animation.world.iter().flatten().all(|t| t.translation.z.abs() < 1e-12));
    // The plant's height in scene units is what was asked for: the mask's median height above
    // the base, in pixels, times the scale the fit chose.
    let asked = SkeletonOptions::default().plant_height;
    let mut heights: Vec<f64> = tracks.plant_extent.iter().flatten().map(|e| s.base_px[1] - e.top as f64).collect();
    heights.sort_by(f64::total_cmp);
    let height = heights[heights.len() / 2] * s.units_per_pixel;
    assert!((height - asked).abs() < 1e-9 * asked, "{height} m against the asked {asked} m");
}

/// A plant cut off by the bottom of the frame: the skeleton takes its base at the bottom edge
/// and says so, naming the option that gives the true base.
#[test]
fn a_plant_running_off_the_bottom_is_said_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_str().unwrap().to_string();
    let synth =
        crate::common::windcap(&["synth", "--out", &d("s"), "--width", "160", "--height", "120", "--frames", "10"]);
    crate::common::ok(&synth);
    for (sub, name) in [("frames", "frame"), ("background", "background")] {
        std::fs::create_dir(dir.path().join(format!("c{sub}"))).unwrap();
        crate::common::ffmpeg(&[
            "-i",
            &d(&format!("s/{sub}/{name}.%04d.png")),
            "-vf",
            "crop=160:96:0:0",
            "-start_number",
            "0",
            &d(&format!("c{sub}/{name}.%04d.png")),
        ]);
    }
    let (frames, background, out_dir) = (d("cframes"), d("cbackground"), d("x"));
    let run = |extra: &[&str]| {
        let mut args = vec!["extract", &frames, "--background", &background, "--out", &out_dir];
        args.extend_from_slice(&["--features", "30", "--groups", "3"]);
        args.extend_from_slice(extra);
        crate::common::windcap(&args)
    };
    let out = run(&[]);
    crate::common::ok(&out);
    let err = crate::common::stderr(&out);
    assert!(err.contains("runs off the bottom of the frame") && err.contains("give --base X,Y"), "{err}");
    let skeleton: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("x/skeleton.json")).unwrap()).unwrap();
    assert_eq!(skeleton["base_px"][1], 95.0, "the base at the bottom edge");
    // With the base given, nothing to say.
    let out = run(&["--base", "80,130"]);
    crate::common::ok(&out);
    assert!(!crate::common::stderr(&out).contains("runs off the bottom"));
}
