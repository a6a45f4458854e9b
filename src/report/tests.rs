//! The report's figures on literal inputs, each checked against its answer worked by hand.

use super::*;

fn shares_of(explained: Option<f64>, beyond: Option<f64>) -> Shares {
    Shares { explained, beyond_one_similarity: beyond, rms_px: 1.0, median_px: 1.0, p90_px: 1.0 }
}

#[test]
fn shares_are_the_motion_and_the_one_similarity_left_and_the_errors_quantiles() {
    // Errors 1, 2, 0 and 3 px: 14 px^2 of 28.
    let squared = vec![vec![1.0, 4.0], vec![0.0, 9.0]];
    let s = shares(&squared, 28.0, 28.0);
    assert_eq!((s.explained, s.beyond_one_similarity), (Some(0.5), Some(0.5)));
    assert_eq!(s.rms_px, 3.5f64.sqrt());
    // Sorted 0, 1, 2, 3: the median at 1.5 rounds to the third, p90 at 2.7 to the fourth.
    assert_eq!((s.median_px, s.p90_px), (2.0, 3.0));
    let still = shares(&squared, 0.0, 0.0);
    assert_eq!((still.explained, still.beyond_one_similarity), (None, None));
    let none = shares(&[], 0.0, 1.0);
    assert_eq!((none.rms_px, none.median_px, none.beyond_one_similarity), (0.0, 0.0, Some(1.0)));
}

#[test]
fn the_grade_turns_at_each_threshold() {
    let at = |used, beyond, noise| grade(used, &shares_of(Some(0.9), beyond), noise);
    assert_eq!(at(GOOD_FEATURES, Some(GOOD_BEYOND_ONE), NOISY_PX), (Grade::Good, Vec::new()));
    // Where one similarity explains everything, the rig leaves nothing to explain.
    assert_eq!(at(GOOD_FEATURES, None, 0.0).0, Grade::Good);
    for (used, beyond, noise, expected) in [
        (GOOD_FEATURES - 1, 0.9, 0.0, Grade::Fair),
        (POOR_FEATURES, 0.9, 0.0, Grade::Fair),
        (POOR_FEATURES - 1, 0.9, 0.0, Grade::Poor),
        (GOOD_FEATURES, 0.69, 0.0, Grade::Fair),
        (GOOD_FEATURES, POOR_BEYOND_ONE, 0.0, Grade::Fair),
        (GOOD_FEATURES, 0.64, 0.0, Grade::Poor),
        (GOOD_FEATURES, 0.9, 0.21, Grade::Fair),
    ] {
        let (g, concerns) = at(used, Some(beyond), noise);
        assert_eq!(g, expected, "{used} features, {beyond} beyond, {noise} px");
        assert_eq!(concerns.len(), 1, "{concerns:?}");
    }
    let (g, concerns) = at(POOR_FEATURES - 1, Some(0.5), 0.3);
    assert_eq!(g, Grade::Poor);
    assert_eq!(concerns.len(), 3);
    assert!(concerns[0].starts_with("only 19 features carry the rig"), "{}", concerns[0]);
    assert!(concerns[1].starts_with("the rig reproduces only 50% "), "{}", concerns[1]);
    assert!(concerns[2].starts_with("the tracks are noisy (0.30 px per axis"), "{}", concerns[2]);
}

#[test]
fn a_similarity_carries_its_own_points_exactly_and_the_errors_follow_the_tracked_frames() {
    let first = [[0.0, 0.0], [2.0, 0.0], [0.0, 1.0], [3.0, 3.0]];
    // Frame 1: every point turned a quarter about the origin, doubled and moved by (5, 1); the
    // fourth also 1 px off in x. Frame 2: the third lost.
    let moved = |p: [f64; 2]| [5.0 - 2.0 * p[1], 1.0 + 2.0 * p[0]];
    let mut tracks: Vec<Vec<Option<[f64; 2]>>> =
        first.iter().map(|&p| vec![Some(p), Some(moved(p)), Some(p)]).collect();
    tracks[3][1] = Some([moved(first[3])[0] + 1.0, moved(first[3])[1]]);
    tracks[2][2] = None;
    let m = Measured {
        ids: vec![0, 1, 2, 3],
        groups: vec![0; 4],
        points: vec![0, 1, 2, 3],
        rig: vec![vec![[0.0; 2]; 3]; 4],
        tracks,
        complete: 3,
    };
    let exact = similarity_errors(&m, &[0, 1, 2], 3);
    assert_eq!(exact.iter().map(Vec::len).collect::<Vec<_>>(), [3, 3, 2]);
    assert!(exact.iter().flatten().all(|&e| e < 1e-20), "{exact:?}");
    let all = similarity_errors(&m, &[0, 1, 2, 3], 3);
    // The one point off pulls the fit, and the least squares leave 1 px^2 less that point's
    // leverage: 1/4 for the translation, plus its centred |c|^2 over the sum of all four's
    // (7.0625 of 12.75) for the turn and scale.
    let frame_1: f64 = all.iter().map(|e| e[1]).sum();
    assert!(all.iter().all(|e| e[1] > 0.0), "{all:?}");
    assert!((frame_1 - (1.0 - 0.25 - 7.0625 / 12.75)).abs() < 1e-12, "{frame_1}");
    // Frame 0 is the identity; at frame 2 the points are back where they were.
    assert!(all.iter().all(|e| e[0] == 0.0 && e.get(2).is_none_or(|&e| e < 1e-20)), "{all:?}");
    assert_eq!(all.iter().map(Vec::len).collect::<Vec<_>>(), [3, 3, 2, 3]);
}

#[test]
fn root_mean_and_percent() {
    assert_eq!(root_mean([&[1.0, 3.0][..], &[5.0][..]]), 3f64.sqrt());
    assert_eq!(root_mean(std::iter::empty()), 0.0);
    assert_eq!((percent(Some(0.456)), percent(Some(-0.2)), percent(None)), ("46%".into(), "-20%".into(), "-".into()));
}

#[test]
fn the_headline_says_what_was_used_and_each_concern_on_its_own_line() {
    let golden = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/extract_report.json");
    let mut r: Report = serde_json::from_str(&std::fs::read_to_string(golden).unwrap()).unwrap();
    r.grade = Grade::Fair;
    r.concerns = vec!["first".into(), "second".into()];
    r.features = FeatureCounts { used: 40, complete: 30, partial: 10, static_rejected: 7, ..r.features };
    r.camera = CameraReport { stabilized: true, rms_px: 1.234, references: 9 };
    r.fidelity.rig = Shares { rms_px: 0.5, ..shares_of(Some(0.9), Some(0.75)) };
    r.fidelity.group_similarity = shares_of(Some(0.95), None);
    assert_eq!(
        r.to_string(),
        "report: a fair capture: 40 features used (30 complete, 10 partial), 7 static rejected, camera motion 1.23 px RMS \
         removed; the rig explains 90% of the motion, 75% of what one rigid plant leaves (a free similarity per group: \
         95%, -); 0.50 px RMS\nreport: first\nreport: second"
    );
    r.camera.stabilized = false;
    assert!(r.to_string().contains(", camera still;"));
}
