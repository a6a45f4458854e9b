use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::fit::{principal_axes, sways};
use super::*;
use crate::model::skeleton::tests::skeleton_of;
use crate::model::{Joint, JointKind};

const FPS: f64 = 24.0;
/// The capture's root leans this far (radians about Z) per unit of wind, from upright.
const LEAN: f64 = 0.08;

/// A damped oscillator's next value: `hz`, damping ratio 0.1, at [`FPS`].
fn step(x: &[f64], t: usize, hz: f64, push: f64) -> f64 {
    let w = std::f64::consts::TAU * hz / FPS;
    let r = (-0.1 * w / (1.0f64 - 0.01).sqrt()).exp();
    if t < 2 { push } else { 2.0 * r * w.cos() * x[t - 1] - r * r * x[t - 2] + push }
}

/// The capture: a trunk, a branch on it and the branch's tip, `seconds` long, in a gusty wind
/// (an envelope of mean 1 with a gust every 10 s). The trunk sways about Z at 1.2 Hz about a
/// lean of [`LEAN`] times the wind from upright, the branch about X at 2 Hz on it; the pushes are
/// white noise times the wind. The trunk's sway is about the diagonal (0.6, 0, 0.8).
fn capture(seconds: f64, seed: u64, scale: f64) -> Skeleton {
    let frames = (seconds * FPS) as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let wind: Vec<f64> = (0..frames)
        .map(|t| {
            let s = t as f64 / FPS;
            let gust = (-(((s % 10.0) - 5.0) / 1.0).powi(2)).exp();
            0.7 + 1.6 * gust
        })
        .collect();
    let (mut trunk, mut branch) = (vec![0.0; frames], vec![0.0; frames]);
    for t in 0..frames {
        let (a, b): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
        trunk[t] = step(&trunk, t, 1.2, scale * 0.004 * wind[t] * a);
        branch[t] = step(&branch, t, 2.0, scale * 0.008 * wind[t] * b);
    }
    let joint = |name: &str, parent, kind| Joint { length: 1.0, ..Joint::new(String::from(name), parent, kind) };
    let joints = vec![
        joint("trunk", None, JointKind::Branch),
        joint("trunk/branch", Some(0), JointKind::Branch),
        joint("trunk/branch/tip", Some(1), JointKind::Tip),
    ];
    let up = Vector3::new(0.0, 1.0, 0.0);
    // The trunk sways about a diagonal, across the lean's axis and the view's.
    let diagonal = Vector3::new(0.6, 0.0, 0.8);
    let pose = |t: usize| {
        let lean = scale * LEAN * wind[t];
        vec![
            Transform {
                translation: Vector3::zeros(),
                rotation: UnitQuaternion::from_scaled_axis(Vector3::z() * lean + diagonal * trunk[t]),
            },
            Transform { translation: up, rotation: UnitQuaternion::from_scaled_axis(Vector3::x() * (0.3 + branch[t])) },
            Transform { translation: up, rotation: UnitQuaternion::identity() },
        ]
    };
    let mut s = skeleton_of(joints, pose(0), Vec::new());
    s.fps = FPS;
    s.set_local_poses((0..frames).map(pose).collect());
    s
}

/// Each joint's world rotation vectors from its mean rotation, and those means.
fn sway_of(s: &Skeleton) -> Vec<Vec<Vector3<f64>>> {
    sways(s).0
}

fn rms(v: &[Vector3<f64>]) -> f64 {
    (v.iter().map(|x| x.norm_squared()).sum::<f64>() / v.len() as f64).sqrt()
}

/// The RMS frequency of a sway, Hz: its acceleration's RMS over its velocity's, over 2 pi.
fn frequency(v: &[Vector3<f64>]) -> f64 {
    let d: Vec<Vector3<f64>> = v.windows(2).map(|w| (w[1] - w[0]) * FPS).collect();
    let dd: Vec<Vector3<f64>> = d.windows(2).map(|w| (w[1] - w[0]) * FPS).collect();
    rms(&dd) / rms(&d) / std::f64::consts::TAU
}

#[test]
fn the_capture_is_fitted_its_modes_and_lean_found() {
    let source = capture(120.0, 1, 1.0);
    let model = fit(&source).unwrap();
    assert_eq!(model.levels[0].joints.len(), 3);
    let trunk = &model.levels[0].joints[0];
    let least = |j: &JointResponse| {
        j.modes.iter().copied().filter(|m| m.frequency_hz > 0.0).min_by(|a, b| a.damping.total_cmp(&b.damping)).unwrap()
    };
    let m = least(trunk);
    assert!((m.frequency_hz - 1.2).abs() < 0.1, "{:?}", trunk.modes);
    assert!((m.damping - 0.1).abs() < 0.06, "{:?}", trunk.modes);
    // The trunk leans about Z with the wind, as the capture was made.
    assert!((trunk.lean[2] - LEAN).abs() < 0.3 * LEAN, "lean {:?}", trunk.lean);
    assert!(trunk.lean[0].abs() < 0.2 * LEAN && trunk.lean[1].abs() < 0.2 * LEAN);
    // A gust every 10 s.
    assert!((model.gusts.rate_hz - 0.1).abs() < 0.03, "{:?}", model.gusts);
    assert!(model.explained > 0.5 && model.explained <= 1.0);
    // wind.json's round trip.
    let text = serde_json::to_string(&model).unwrap();
    assert_eq!(serde_json::from_str::<WindModel>(&text).unwrap(), model);
}

#[test]
fn new_wind_at_the_captures_settings_sways_as_the_capture() {
    let source = capture(60.0, 2, 1.0);
    let model = fit(&source).unwrap();
    let mut made = source.clone();
    let o = WindOptions { seconds: 120.0, seed: 9, ..Default::default() };
    synthesize(&mut made, &model, &o).unwrap();
    assert_eq!(made.frames(), 2880);
    let (a, b) = (sway_of(&source), sway_of(&made));
    for j in 0..3 {
        let (ra, rb) = (rms(&a[j]), rms(&b[j]));
        assert!((rb / ra - 1.0).abs() < 0.2, "joint {j}: sway {rb} against the capture's {ra}");
        let (fa, fb) = (frequency(&a[j]), frequency(&b[j]));
        assert!((fb / fa - 1.0).abs() < 0.15, "joint {j}: {fb} Hz against the capture's {fa} Hz");
    }
    // The sway keeps its direction: the trunk's principal axis is the capture's.
    let (ua, ub) = (principal_axes(&a[0])[0], principal_axes(&b[0])[0]);
    assert!(ua.dot(&ub).abs() > 10f64.to_radians().cos(), "{ua:?} against {ub:?}");
    // The gusts come as often and as strong: the new motion's own fit finds them.
    let again = fit(&made).unwrap();
    let (g, h) = (&model.gusts, &again.gusts);
    assert!((h.rate_hz / g.rate_hz - 1.0).abs() < 0.3, "{h:?} against {g:?}");
    assert!(((h.peak / h.base) / (g.peak / g.base) - 1.0).abs() < 0.3, "{h:?} against {g:?}");
    // Lengths kept: every translation is the capture's.
    for p in &made.local {
        for (t, r) in p.iter().zip(&source.local[0]) {
            assert!((t.translation - r.translation).norm() < 1e-12);
        }
    }
    // Not a replay: the trunk's sway forgets itself within 2 s.
    let z: Vec<f64> = b[0].iter().map(|v| v.z).collect();
    let lag = (2.0 * FPS) as usize;
    let var: f64 = z.iter().map(|v| v * v).sum();
    for l in lag..z.len() / 2 {
        let c: f64 = z.iter().zip(&z[l..]).map(|(p, q)| p * q).sum::<f64>() / var;
        assert!(c < 0.5, "autocorrelation {c} at {l} frames");
    }
    // The same seed, the same motion.
    let mut again = source.clone();
    synthesize(&mut again, &model, &o).unwrap();
    assert_eq!(again.local, made.local);
}

#[test]
fn strength_scales_the_sway_and_direction_turns_the_lean() {
    let source = capture(60.0, 3, 1.0);
    let model = fit(&source).unwrap();
    let run = |strength: f64, direction_deg: f64| {
        let mut s = source.clone();
        synthesize(
            &mut s,
            &model,
            &WindOptions { seconds: 60.0, strength, direction_deg, seed: 4, ..Default::default() },
        )
        .unwrap();
        s
    };
    let (one, two) = (run(1.0, 0.0), run(2.0, 0.0));
    for j in 0..3 {
        let ratio = rms(&sway_of(&two)[j]) / rms(&sway_of(&one)[j]);
        assert!((ratio - 2.0).abs() < 0.02, "joint {j}: {ratio}");
    }
    // The trunk's mean rotation from upright (the capture's still-air pose): LEAN about +Z
    // downwind, and about -Z with the wind turned round.
    let mean_lean = |s: &Skeleton| {
        let r: Vector3<f64> = s.local.iter().map(|p| p[0].rotation.scaled_axis()).sum();
        r / s.frames() as f64
    };
    let (ahead, behind) = (mean_lean(&one), mean_lean(&run(1.0, 180.0)));
    assert!((ahead.z - LEAN).abs() < 0.3 * LEAN, "{ahead:?}");
    assert!((behind.z + LEAN).abs() < 0.3 * LEAN, "{behind:?}");
    let quarter = mean_lean(&run(1.0, 90.0));
    // +90 about +Y takes +Z to +X.
    assert!((quarter.x - LEAN).abs() < 0.3 * LEAN && quarter.z.abs() < 0.3 * LEAN, "{quarter:?}");
}

#[test]
fn a_loop_is_seamless_and_bad_choices_are_refused() {
    let source = capture(30.0, 5, 1.0);
    let model = fit(&source).unwrap();
    let mut made = source.clone();
    let (inside, seam) =
        synthesize(&mut made, &model, &WindOptions { seconds: 10.0, looped: true, seed: 2, ..Default::default() })
            .unwrap();
    assert!(seam <= inside, "seam {seam} against the largest step {inside}");
    assert!(made.cycle.is_some());
    let refused = |o: WindOptions| synthesize(&mut source.clone(), &model, &o).is_err();
    assert!(refused(WindOptions { seconds: 0.0, ..Default::default() }));
    assert!(refused(WindOptions { strength: -1.0, ..Default::default() }));
    assert!(refused(WindOptions { gustiness: f64::NAN, ..Default::default() }));
    assert!(refused(WindOptions { direction_deg: f64::INFINITY, ..Default::default() }));
    // Too short, too still, another skeleton's model.
    assert!(fit(&capture(3.0, 1, 1.0)).is_err());
    assert!(fit(&capture(20.0, 1, 0.0)).is_err());
    let mut other = source.clone();
    other.joints[2].name = "trunk/branch/leaf".into();
    assert!(synthesize(&mut other, &model, &WindOptions::default()).is_err());
}
