//! The cluster stage: bodies of known motion grouped exactly through the library, the command
//! line's refusals, the subspace distance's own count.

use windcap::cluster::distance::Paths;
use windcap::cluster::hierarchy::{ClusterOptions, Cut, Distance, Features, cluster_features};

use crate::common::{small_tracked_shot, stderr, windcap};

/// `per_body` features on each of three bodies, each turning about its own pivot at its own
/// rate (and the third also sliding), over `frames` frames: the body of each feature.
fn three_bodies(per_body: usize, frames: usize) -> (Features, Vec<usize>) {
    let pivots = [[100.0f32, 200.0], [300.0, 120.0], [220.0, 320.0]];
    let (mut x, mut y) = (vec![Vec::new(); frames], vec![Vec::new(); frames]);
    let mut body = Vec::new();
    for (b, pivot) in pivots.iter().enumerate() {
        for k in 0..per_body {
            // Points on a small spiral about the pivot, so the body spreads in both axes.
            let (r, a0) = (10.0 + 3.0 * k as f32, 0.9 * k as f32);
            for t in 0..frames {
                let tf = t as f32;
                let angle = a0 + [0.04, -0.03, 0.02][b] * tf * (1.0 + 0.3 * (0.2 * tf + b as f32).sin());
                let slide = if b == 2 { 0.8 * tf } else { 0.0 };
                x[t].push(pivot[0] + r * angle.cos() + slide);
                y[t].push(pivot[1] + r * angle.sin());
            }
            body.push(b);
        }
    }
    let ids = (0..body.len()).collect();
    (Features { ids, width: 400, height: 400, paths: Paths { x, y } }, body)
}

/// Whether `labels` group the features exactly as `truth` does (up to the groups' names).
fn same_partition(labels: &[usize], truth: &[usize]) -> bool {
    let mut map = std::collections::HashMap::new();
    let mut back = std::collections::HashMap::new();
    labels.iter().zip(truth).all(|(&l, &t)| *map.entry(l).or_insert(t) == t && *back.entry(t).or_insert(l) == l)
}

#[test]
fn three_rigid_bodies_are_three_groups_under_every_distance_that_sees_rigidity() {
    let (features, body) = three_bodies(12, 40);
    for distance in [Distance::Rigid, Distance::Product, Distance::Subspace] {
        let o = ClusterOptions { distance, cut: Cut::Groups(3), ..ClusterOptions::default() };
        let h = cluster_features(&features, &o).unwrap();
        assert_eq!(h.terminal_labels.len(), 36);
        assert!(same_partition(&h.terminal_labels, &body), "{distance:?}: {:?}", h.terminal_labels);
        // The dendrogram: n - 1 merges, heights not decreasing (Ward), the last holding all.
        assert_eq!(h.linkage.len(), 35);
        assert!(h.linkage.windows(2).all(|w| w[0].2 <= w[1].2), "{distance:?}");
        assert_eq!(h.linkage[34].3, 36);
    }
    // The automatic cut finds the three bodies by itself.
    let h = cluster_features(&features, &ClusterOptions::default()).unwrap();
    assert_eq!(h.cuts[0].groups, 3, "{}", h.cut_reason);
    assert!(same_partition(&h.terminal_labels, &body));
}

#[test]
fn a_hierarchy_round_trips_through_its_json() {
    let (features, _) = three_bodies(6, 20);
    let h = cluster_features(&features, &ClusterOptions { cut: Cut::Groups(3), ..ClusterOptions::default() }).unwrap();
    let text = serde_json::to_string(&h).unwrap();
    let back: windcap::cluster::hierarchy::Hierarchy = serde_json::from_str(&text).unwrap();
    assert_eq!(back, h);
}

#[test]
fn cluster_refuses_more_groups_than_features_and_broken_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = small_tracked_shot(dir.path(), 20);
    let out = windcap(&[
        "cluster",
        tracks.to_str().unwrap(),
        "--out",
        dir.path().join("c").to_str().unwrap(),
        "--groups",
        "500",
    ]);
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("500 groups"), "{}", stderr(&out));
    // A NaN in a track is refused when the file is read.
    let text = std::fs::read_to_string(&tracks).unwrap();
    let broken = dir.path().join("broken.json");
    let at = text.find("\"positions\": [").and_then(|i| text[i + 14..].find('[').map(|j| i + 14 + j + 1)).unwrap();
    let mut bad = text.clone();
    bad.replace_range(at..at + 1, "NaN, ");
    std::fs::write(&broken, bad).unwrap();
    let out = windcap(&["cluster", broken.to_str().unwrap(), "--out", dir.path().join("c2").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(stderr(&out).contains("broken.json"), "{}", stderr(&out));
    // A camera motion of the wrong length, or one that cannot be inverted, is refused too.
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let frames = value["frames"].as_u64().unwrap() as usize;
    for (camera, why) in [
        (vec![[1.0, 0.0, 0.0, 0.0]; frames - 1], "camera has"),
        (vec![[0.0, 0.0, 1.0, 2.0]; frames], "not an invertible similarity"),
    ] {
        value["camera"] = serde_json::json!(camera);
        std::fs::write(&broken, serde_json::to_string(&value).unwrap()).unwrap();
        let out = windcap(&["cluster", broken.to_str().unwrap(), "--out", dir.path().join("c3").to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
        assert!(stderr(&out).contains("broken.json") && stderr(&out).contains(why), "{}", stderr(&out));
    }
}

/// `--distance subspace` repeats itself byte for byte, counts its own groups with the automatic
/// cut and says so, and labels every feature.
#[test]
fn the_subspace_distance_repeats_itself_and_counts_its_groups() {
    let dir = tempfile::tempdir().unwrap();
    let tracks = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/input/tracks.json");
    let out = dir.path().join("c");
    let run = || {
        let done =
            windcap(&["cluster", tracks.to_str().unwrap(), "--out", out.to_str().unwrap(), "--distance", "subspace"]);
        assert!(done.status.success(), "{}", stderr(&done));
        std::fs::read(out.join("hierarchy.json")).unwrap()
    };
    let first = run();
    std::fs::remove_dir_all(&out).unwrap();
    assert!(first == run(), "a second run wrote other bytes");
    let h: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(h["distance"], "subspace");
    assert!(h["cut_reason"].as_str().unwrap().contains("normalised cut"), "{}", h["cut_reason"]);
    let labels: Vec<u64> = h["terminal_labels"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    let groups = h["cuts"][0]["groups"].as_u64().unwrap();
    assert_eq!(labels.len(), h["features"].as_array().unwrap().len());
    assert!((3..=16).contains(&groups), "{groups} groups");
    assert!((0..groups).all(|g| labels.contains(&g)), "a group is empty: {labels:?}");
}
