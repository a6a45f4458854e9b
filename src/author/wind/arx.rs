//! One joint's sway as a linear system: an autoregressive model with its parent's sway as an
//! exogenous input (ARX), fitted by least squares, its poles read as damped modes, and run
//! forward on new forcing.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The autoregression's order: three damped modes a component.
pub const AR_ORDER: usize = 6;
/// How many lags of the parent's sway (0, 1, 2 frames) enter a child's.
pub const PARENT_LAGS: usize = 3;
/// The largest pole radius a fitted model keeps: a mode that would not decay is damped to it.
pub const MAX_POLE: f64 = 0.995;

/// A fitted component: `x[t] = sum_k ar[k] x[t-1-k] + sum_m from_parent[m] p[t-m] + e[t]`, the
/// innovation `e` of standard deviation `sigma`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Arx {
    pub ar: Vec<f64>,
    /// Empty for a root, which has no parent.
    pub from_parent: Vec<f64>,
    pub sigma: f64,
    /// The share of the component's variance the one-step prediction explains.
    pub explained: f64,
}

/// A pole pair of the autoregression: a damped oscillation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    pub frequency_hz: f64,
    /// The damping ratio (0: undamped, 1: critical).
    pub damping: f64,
}

/// Fits `x` (one component of a joint's sway, a sample per frame) by least squares, with
/// `parent` (the same component of the parent's sway) as input where there is one; the
/// innovations are returned beside the model. `None` when there are too few frames. Its poles
/// are pulled inside (`stabilise`): a real one to a time constant of an eighth of `x`, a complex
/// one to [`MAX_POLE`].
pub fn fit(x: &[f64], parent: Option<&[f64]>) -> Option<(Arx, Vec<f64>)> {
    // A drift slower than an eighth of the capture is not in it to fit.
    let drift = (-8.0 / x.len() as f64).exp();
    let lags = if parent.is_some() { PARENT_LAGS } else { 0 };
    let width = AR_ORDER + lags;
    let start = AR_ORDER.max(lags);
    if x.len() < start + 4 * width {
        return None;
    }
    let row = |t: usize| -> Vec<f64> {
        let mut r: Vec<f64> = (0..AR_ORDER).map(|k| x[t - 1 - k]).collect();
        if let Some(p) = parent {
            r.extend((0..lags).map(|m| p[t - m]));
        }
        r
    };
    let mut normal = DMatrix::<f64>::zeros(width, width);
    let mut right = DVector::<f64>::zeros(width);
    for (t, &value) in x.iter().enumerate().skip(start) {
        let r = DVector::from_vec(row(t));
        normal.ger(1.0, &r, &r, 1.0);
        right.axpy(value, &r, 1.0);
    }
    // A ridge of a millionth of the mean diagonal keeps a still joint's system solvable.
    let ridge = 1e-6 * normal.trace() / width as f64 + 1e-300;
    for d in 0..width {
        normal[(d, d)] += ridge;
    }
    let solved = normal.cholesky()?.solve(&right);
    let mut ar: Vec<f64> = solved.iter().take(AR_ORDER).copied().collect();
    stabilise(&mut ar, drift);
    let from_parent: Vec<f64> = solved.iter().skip(AR_ORDER).copied().collect();
    let mut innovations = vec![0.0; x.len()];
    for (t, e) in innovations.iter_mut().enumerate().skip(start) {
        let r = row(t);
        let predicted: f64 = ar.iter().chain(&from_parent).zip(&r).map(|(a, v)| a * v).sum();
        *e = x[t] - predicted;
    }
    let used = &innovations[start..];
    let sigma = (used.iter().map(|e| e * e).sum::<f64>() / used.len() as f64).sqrt();
    let mean = x[start..].iter().sum::<f64>() / used.len() as f64;
    let spread = x[start..].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / used.len() as f64;
    let explained = if spread > 0.0 { (1.0 - sigma * sigma / spread).max(0.0) } else { 0.0 };
    Some((Arx { ar, from_parent, sigma, explained }, innovations))
}

/// The poles of the autoregression `ar`: the eigenvalues of its companion matrix.
fn poles(ar: &[f64]) -> Vec<nalgebra::Complex<f64>> {
    let n = ar.len();
    if n == 0 {
        return Vec::new();
    }
    let mut companion = DMatrix::<f64>::zeros(n, n);
    for (k, a) in ar.iter().enumerate() {
        companion[(0, k)] = *a;
    }
    for k in 1..n {
        companion[(k, k - 1)] = 1.0;
    }
    companion.complex_eigenvalues().iter().copied().collect()
}

/// The largest pole radius of `ar`.
pub fn largest_pole(ar: &[f64]) -> f64 {
    poles(ar).iter().map(|z| z.norm()).fold(0.0, f64::max)
}

/// The autoregression whose poles are `poles` (complex ones in conjugate pairs): the
/// coefficients of `z^n - a_1 z^(n-1) - ... - a_n`.
fn from_poles(poles: &[nalgebra::Complex<f64>]) -> Vec<f64> {
    let mut poly = vec![nalgebra::Complex::new(1.0, 0.0)];
    for p in poles {
        let mut next = vec![nalgebra::Complex::new(0.0, 0.0); poly.len() + 1];
        for (k, c) in poly.iter().enumerate() {
            next[k] += c;
            next[k + 1] -= c * p;
        }
        poly = next;
    }
    poly.iter().skip(1).map(|c| -c.re).collect()
}

/// Pulls the poles of `ar` inside: a real one (a drift, no oscillation) to at most `drift`, a
/// complex one to at most [`MAX_POLE`], so the model decays and wanders no slower than its
/// capture could show.
fn stabilise(ar: &mut Vec<f64>, drift: f64) {
    let mut poles = poles(ar);
    let mut moved = false;
    for z in &mut poles {
        let r = z.norm();
        let most = if z.im.abs() < 1e-12 { drift.min(MAX_POLE) } else { MAX_POLE };
        if r > most {
            *z *= most / r;
            moved = true;
        }
    }
    if moved {
        *ar = from_poles(&poles);
    }
}

/// The damped modes of `ar` at `fps`: each complex pole pair once, and each real pole as a
/// mode of no frequency; slowest first.
pub fn modes(ar: &[f64], fps: f64) -> Vec<Mode> {
    let mut out: Vec<Mode> = poles(ar)
        .iter()
        .filter(|z| z.im >= 0.0 && z.norm() > 0.0)
        .map(|z| {
            let (r, theta) = (z.norm().ln(), z.im.atan2(z.re));
            let damping = if r == 0.0 && theta == 0.0 { 0.0 } else { -r / (r * r + theta * theta).sqrt() };
            Mode { frequency_hz: theta * fps / std::f64::consts::TAU, damping }
        })
        .collect();
    out.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz).then(a.damping.total_cmp(&b.damping)));
    out
}

/// The frequency, Hz, at which the autoregression `ar` at `fps` responds most to white noise:
/// the peak of `1 / |1 - sum_k a_k e^(-i w (k + 1))|^2` over 512 frequencies up to Nyquist's.
pub fn peak_frequency(ar: &[f64], fps: f64) -> f64 {
    let gain = |w: f64| {
        let (mut re, mut im) = (1.0, 0.0);
        for (k, a) in ar.iter().enumerate() {
            let phase = w * (k + 1) as f64;
            re -= a * phase.cos();
            im += a * phase.sin();
        }
        1.0 / (re * re + im * im).max(1e-300)
    };
    let steps = 512;
    let best = (1..=steps).max_by(|&a, &b| {
        let w = |k: usize| std::f64::consts::PI * k as f64 / steps as f64;
        gain(w(a)).total_cmp(&gain(w(b)))
    });
    best.map_or(0.0, |k| 0.5 * fps * k as f64 / steps as f64)
}

impl Arx {
    /// The response to `forcing` (the innovations, one a frame) and `parent` (the parent's
    /// sway, where the model has an input), from rest.
    pub fn run(&self, forcing: &[f64], parent: Option<&[f64]>) -> Vec<f64> {
        let mut x = vec![0.0; forcing.len()];
        for t in 0..forcing.len() {
            let mut v = forcing[t];
            for (k, a) in self.ar.iter().enumerate() {
                if t > k {
                    v += a * x[t - 1 - k];
                }
            }
            if let Some(p) = parent {
                for (m, b) in self.from_parent.iter().enumerate() {
                    if t >= m {
                        v += b * p[t - m];
                    }
                }
            }
            x[t] = v;
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// A damped oscillator of `hz` and damping `zeta`, sampled at `fps`, driven by white noise.
    fn oscillator(hz: f64, zeta: f64, fps: f64, frames: usize, seed: u64) -> Vec<f64> {
        let w = std::f64::consts::TAU * hz / fps;
        let r = (-zeta * w / (1.0 - zeta * zeta).sqrt()).exp();
        let (a1, a2) = (2.0 * r * w.cos(), -r * r);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut x = vec![0.0; frames];
        for t in 2..frames {
            let e: f64 = StandardNormal.sample(&mut rng);
            x[t] = a1 * x[t - 1] + a2 * x[t - 2] + 0.01 * e;
        }
        x
    }

    #[test]
    fn a_damped_oscillator_is_found_at_its_frequency() {
        let x = oscillator(1.5, 0.05, 30.0, 3000, 1);
        let (model, innovations) = fit(&x, None).unwrap();
        assert!((model.sigma - 0.01).abs() < 0.001, "innovations {}", model.sigma);
        assert_eq!(innovations.len(), x.len());
        // The strongest mode: the least damped.
        let modes = modes(&model.ar, 30.0);
        let least = modes.iter().filter(|m| m.frequency_hz > 0.0).min_by(|a, b| a.damping.total_cmp(&b.damping));
        let m = least.unwrap();
        assert!((m.frequency_hz - 1.5).abs() < 0.05, "{modes:?}");
        assert!((m.damping - 0.05).abs() < 0.03, "{modes:?}");
        assert!((peak_frequency(&model.ar, 30.0) - 1.5).abs() < 0.05);
        assert!(largest_pole(&model.ar) <= MAX_POLE);
    }

    #[test]
    fn poles_rebuild_their_autoregression_and_a_drift_is_pulled_in() {
        let ar = vec![1.6, -0.9, 0.2, 0.05, -0.02, 0.01];
        assert!(from_poles(&poles(&ar)).iter().zip(&ar).all(|(a, b)| (a - b).abs() < 1e-9));
        // A random walk's pole at 1 becomes the drift's.
        let mut walk = vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        stabilise(&mut walk, 0.9);
        assert!((largest_pole(&walk) - 0.9).abs() < 1e-6, "{walk:?}");
    }

    #[test]
    fn a_child_carried_by_its_parent_takes_its_motion_as_input() {
        let parent = oscillator(0.8, 0.1, 24.0, 2000, 2);
        let own = oscillator(2.5, 0.1, 24.0, 2000, 3);
        let child: Vec<f64> = parent.iter().zip(&own).map(|(p, o)| 0.7 * p + o).collect();
        let (model, _) = fit(&child, Some(&parent)).unwrap();
        let gain: f64 = model.from_parent.iter().sum::<f64>() / (1.0 - model.ar.iter().sum::<f64>());
        assert!((gain - 0.7).abs() < 0.05, "steady gain {gain}");
        // Run on its own innovations and the parent, it gives back the child.
        let (_, e) = fit(&child, Some(&parent)).unwrap();
        let again = model.run(&e, Some(&parent));
        let late = (child.len() - 500)..child.len();
        let err = late.clone().map(|t| (again[t] - child[t]).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "{err}");
        assert!(fit(&child[..20], Some(&parent[..20])).is_none());
    }
}
