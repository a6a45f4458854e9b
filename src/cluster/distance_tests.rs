//! The distance against literal cases and its own definition, term by term.

use super::*;
use crate::cluster::passes::angle_between;

/// Three features: 0 and 1 side by side moving right, 2 beside them moving up.
fn paths() -> Paths {
    let mut x = Vec::new();
    let mut y = Vec::new();
    for t in 0..6 {
        let s = t as f32;
        x.push(vec![s, s + 3.0, 6.0]);
        y.push(vec![0.0, 0.0, -s]);
    }
    Paths { x, y }
}

#[test]
fn angles_wrap_and_still_features_count_as_unrelated() {
    assert!((angle_between(3.0, -3.0) - (std::f32::consts::TAU - 6.0)).abs() < 1e-6);
    assert_eq!(angle_between(f32::NAN, 1.0), std::f32::consts::FRAC_PI_2);
    assert_eq!(angle_between(0.5, 0.5), 0.0);
}

#[test]
fn motion_separates_what_position_cannot() {
    let p = paths();
    let d = compute_distances(&p, Composite::Product, 10.0).unwrap();
    // Pairs (0,1), (0,2), (1,2): 0 and 1 move alike, so their product is 0.
    assert_eq!(d.condensed[0], 0.0);
    assert!(d.condensed[1] > 0.0 && d.condensed[2] > 0.0);
    assert_eq!(d.inlier_frames.len(), 5);
    let position = compute_distances(&p, Composite::Position, 10.0).unwrap();
    assert!(position.condensed[0] > 0.0);
}

#[test]
fn matches_a_direct_computation() {
    let p = paths();
    let d = compute_distances(&p, Composite::Sum, 10.0).unwrap();
    let dirs = directions(&p);
    let (i, j) = (1, 2);
    let mut expect = 0.0;
    for ((x, y), dir) in p.x.iter().zip(&p.y).zip(&dirs) {
        let pos = ((x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2)).sqrt() as f64;
        expect += pos / d.sigma_position_px + angle_between(dir[i], dir[j]) as f64 / d.sigma_angle_rad;
    }
    assert!((d.condensed[2] - expect / 5.0).abs() < 1e-5 * expect, "{} vs {}", d.condensed[2], expect / 5.0);
}

#[test]
fn a_partial_track_counts_over_the_frames_it_was_tracked_in() {
    let mut p = paths();
    // Feature 2 lost after frame 3: its pairs count at velocity frames 0, 1 and 2 only.
    for t in 4..6 {
        (p.x[t][2], p.y[t][2]) = (f32::NAN, f32::NAN);
    }
    let d = compute_distances(&p, Composite::Sum, 10.0).unwrap();
    let dirs = directions(&p);
    let term = |t: usize, i: usize, j: usize| {
        let pos = ((p.x[t][i] - p.x[t][j]).powi(2) + (p.y[t][i] - p.y[t][j]).powi(2)).sqrt() as f64;
        pos / d.sigma_position_px + angle_between(dirs[t][i], dirs[t][j]) as f64 / d.sigma_angle_rad
    };
    let (with_lost, whole) =
        ((0..3).map(|t| term(t, 1, 2)).sum::<f64>() / 3.0, (0..5).map(|t| term(t, 0, 1)).sum::<f64>() / 5.0);
    assert!((d.condensed[2] - with_lost).abs() < 1e-5 * with_lost, "{} vs {with_lost}", d.condensed[2]);
    assert!((d.condensed[0] - whole).abs() < 1e-5 * whole.max(1e-6), "{} vs {whole}", d.condensed[0]);
    assert!(d.condensed.iter().all(|v| v.is_finite()));
}

#[test]
fn rigid_matches_a_direct_computation_and_ignores_overlap() {
    // 0 and 1 ride one rigid body turning about the origin; 2 sits on 0's spot but moves
    // on its own.
    let (mut x, mut y) = (Vec::new(), Vec::new());
    for t in 0..8 {
        let a = 0.1 * (t as f32 * 0.9).sin();
        let (c, s) = (a.cos(), a.sin());
        x.push(vec![10.0 * c, 20.0 * c, 10.0 + (t as f32 * 1.7).sin()]);
        y.push(vec![10.0 * s, 20.0 * s, 0.4 * t as f32]);
    }
    let p = Paths { x, y };
    let d = compute_distances(&p, Composite::Rigid, 10.0).unwrap();
    assert!(d.condensed[0] < 1e-4, "one rigid body: {}", d.condensed[0]);
    assert!(d.condensed[1] > 10.0 * d.condensed[0].max(1e-6));
    let dirs = directions(&p);
    let dist = |t: usize, i: usize, j: usize| {
        ((p.x[t][i] - p.x[t][j]).powi(2) + (p.y[t][i] - p.y[t][j]).powi(2)).sqrt() as f64
    };
    let (i, j) = (1, 2);
    let mean = (0..8).map(|t| dist(t, i, j)).sum::<f64>() / 8.0;
    let expect =
        (0..7).map(|t| (dist(t, i, j) - mean).abs() * angle_between(dirs[t][i], dirs[t][j]) as f64).sum::<f64>()
            / 7.0
            / (d.sigma_position_px * d.sigma_angle_rad);
    assert!((d.condensed[2] - expect).abs() < 1e-4 * expect, "{} vs {expect}", d.condensed[2]);
}

#[test]
fn no_motion_and_too_few_features_are_errors() {
    let still = Paths { x: vec![vec![0.0, 1.0, 2.0]; 4], y: vec![vec![0.0; 3]; 4] };
    assert!(compute_distances(&still, Composite::Product, 2.0).unwrap_err().to_string().contains("do not move"));
    assert!(compute_distances(&still, Composite::Position, 2.0).is_ok());
    let two = Paths { x: vec![vec![0.0, 1.0]; 4], y: vec![vec![0.0; 2]; 4] };
    assert!(compute_distances(&two, Composite::Product, 2.0).unwrap_err().to_string().contains("at least 3"));
    let mut infinite = paths();
    infinite.y[3][1] = f32::INFINITY;
    assert!(compute_distances(&infinite, Composite::Rigid, 2.0).unwrap_err().to_string().contains("finite"));
    // Everything sliding together: no motion differs.
    let slide = Paths {
        x: (0..4).map(|t| vec![t as f32, 1.0 + t as f32, 5.0 + t as f32]).collect(),
        y: vec![vec![0.0, 2.0, 1.0]; 4],
    };
    assert!(compute_distances(&slide, Composite::Rigid, 2.0).unwrap_err().to_string().contains("move alike"));
    // Everything turning together, a quarter turn a frame (exact in floating point), keeps
    // every distance: nothing for the rigid variant.
    let points = [(0.0f32, 0.0f32), (3.0, 1.0), (1.0, 4.0)];
    let turned = |t: usize| points.map(|p| (0..t).fold(p, |q, _| (-q.1, q.0)));
    let spin = Paths {
        x: (0..4).map(|t| turned(t).iter().map(|p| p.0).collect()).collect(),
        y: (0..4).map(|t| turned(t).iter().map(|p| p.1).collect()).collect(),
    };
    assert!(compute_distances(&spin, Composite::Rigid, 2.0).unwrap_err().to_string().contains("keeps its distance"));
    assert!(compute_distances(&spin, Composite::Product, 2.0).is_ok());
}

/// The vector instructions change no bit of the result: each sum keeps its order.
#[test]
fn every_instruction_set_gives_the_same_bits() {
    let mut p = Paths { x: Vec::new(), y: Vec::new() };
    // 37 features (rows of every length modulo 8), partial and still ones among them.
    for t in 0..12 {
        let s = t as f32;
        p.x.push((0..37).map(|i| i as f32 * 1.7 + (s * (0.3 + 0.05 * i as f32)).sin() * 4.0).collect());
        p.y.push(
            (0..37).map(|i| (i % 5) as f32 * 3.1 + if i % 7 == 0 { 0.0 } else { s * 0.2 * (i % 3) as f32 }).collect(),
        );
    }
    for t in 7..12 {
        (p.x[t][4], p.y[t][4]) = (f32::NAN, f32::NAN);
    }
    (p.x[0][9], p.y[0][9]) = (f32::NAN, f32::NAN);
    for composite in [Composite::Rigid, Composite::Product, Composite::Sum, Composite::Position] {
        let vector = distances_on(pulp::Arch::new(), &p, composite, 1.5).unwrap();
        let scalar = distances_on(pulp::Arch::Scalar, &p, composite, 1.5).unwrap();
        let bits = |d: &Distances| d.condensed.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&vector), bits(&scalar), "{composite:?}");
        assert_eq!(vector.sigma_position_px.to_bits(), scalar.sigma_position_px.to_bits());
        assert_eq!(vector.inlier_frames, scalar.inlier_frames);
    }
}
