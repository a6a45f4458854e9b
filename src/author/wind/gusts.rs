//! The wind's strength over time as the plant felt it: an envelope read off how hard every joint
//! is being pushed (its innovations), its gusts counted and measured, and new envelopes made of
//! stretches of it in a new order, so their gusts come as often, as strong and as long.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The envelope's smoothing, seconds (a Gaussian's standard deviation).
pub const SMOOTHING_S: f64 = 0.5;

/// The capture's gusts, and the wind between them. Strengths are shares of the envelope's mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Gusts {
    /// The envelope between gusts (its median there).
    pub base: f64,
    /// How much the wind between gusts wanders (its standard deviation there, over the base).
    pub wander: f64,
    /// Gusts a second.
    pub rate_hz: f64,
    /// A gust's peak above the base: the mean and its spread over the gusts.
    pub peak: f64,
    pub peak_spread: f64,
    /// From half its peak to the peak, and back, seconds (mean over the gusts).
    pub rise_s: f64,
    pub fall_s: f64,
    /// How many gusts the capture had.
    pub count: usize,
}

/// `values` smoothed by a Gaussian of `sigma` samples, the ends reflected (or wrapped).
pub fn smooth(values: &[f64], sigma: f64, wrap: bool) -> Vec<f64> {
    let n = values.len() as isize;
    let reach = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f64> = (-reach..=reach).map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp()).collect();
    let at = |i: isize| -> f64 {
        let j = if wrap {
            i.rem_euclid(n)
        } else {
            let mut j = i;
            while j < 0 || j >= n {
                j = if j < 0 { -j - 1 } else { 2 * n - 1 - j };
            }
            j
        };
        values[j as usize]
    };
    (0..n)
        .map(|i| {
            let (mut sum, mut weight) = (0.0, 0.0);
            for (k, w) in (-reach..=reach).zip(&kernel) {
                sum += w * at(i + k);
                weight += w;
            }
            sum / weight
        })
        .collect()
}

/// The envelope of the push `power` (each frame's mean squared innovation over every joint,
/// each joint's in units of its own), smoothed over [`SMOOTHING_S`] at `fps` and scaled to a
/// mean of 1.
pub fn envelope(power: &[f64], fps: f64) -> Vec<f64> {
    let smoothed = smooth(power, SMOOTHING_S * fps, false);
    let amplitude: Vec<f64> = smoothed.iter().map(|p| p.max(0.0).sqrt()).collect();
    let mean = amplitude.iter().sum::<f64>() / amplitude.len().max(1) as f64;
    if mean > 0.0 { amplitude.iter().map(|a| a / mean).collect() } else { vec![1.0; power.len()] }
}

/// The gusts of `envelope` (mean 1) at `fps`: stretches above its mean plus one standard
/// deviation, each measured from its peak.
pub fn measure(envelope: &[f64], fps: f64) -> Gusts {
    let n = envelope.len();
    let mean = envelope.iter().sum::<f64>() / n as f64;
    let sd = (envelope.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    let above: Vec<bool> = envelope.iter().map(|&v| v > mean + sd).collect();
    let mut stretches = Vec::new();
    let mut t = 0;
    while t < n {
        if above[t] {
            let s = t;
            while t < n && above[t] {
                t += 1;
            }
            stretches.push((s, t));
        }
        t += 1;
    }
    let mut calm: Vec<f64> = (0..n).filter(|&t| !above[t]).map(|t| envelope[t]).collect();
    calm.sort_by(f64::total_cmp);
    let base = if calm.is_empty() { mean } else { calm[calm.len() / 2] };
    let wander = if calm.len() > 1 {
        let m = calm.iter().sum::<f64>() / calm.len() as f64;
        (calm.iter().map(|v| (v - m).powi(2)).sum::<f64>() / calm.len() as f64).sqrt() / base.max(1e-12)
    } else {
        0.0
    };
    let (mut peaks, mut rises, mut falls) = (Vec::new(), Vec::new(), Vec::new());
    for &(s, e) in &stretches {
        let top = (s..e).max_by(|&a, &b| envelope[a].total_cmp(&envelope[b])).unwrap_or(s);
        let half = base + 0.5 * (envelope[top] - base);
        let mut up = top;
        while up > 0 && envelope[up] > half {
            up -= 1;
        }
        let mut down = top;
        while down + 1 < n && envelope[down] > half {
            down += 1;
        }
        peaks.push(envelope[top] - base);
        // A raised cosine from the base to its peak over D passes half its height at D / 2.
        rises.push(2.0 * (top - up) as f64 / fps);
        falls.push(2.0 * (down - top) as f64 / fps);
    }
    let mean_of = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    let peak = mean_of(&peaks);
    let peak_spread = (peaks.iter().map(|p| (p - peak).powi(2)).sum::<f64>() / peaks.len().max(1) as f64).sqrt();
    Gusts {
        base,
        wander,
        rate_hz: stretches.len() as f64 * fps / n as f64,
        peak,
        peak_spread,
        rise_s: mean_of(&rises),
        fall_s: mean_of(&falls),
        count: stretches.len(),
    }
}

/// How long a stretch of the capture's envelope a new one is made of, and how long two
/// stretches cross-fade, seconds.
pub const BLOCK_S: f64 = 10.0;
pub const FADE_S: f64 = 1.0;

/// A new envelope of `frames` made of stretches of the capture's `envelope` ([`BLOCK_S`] long,
/// each from a random place, cross-faded over [`FADE_S`]), scaled to a mean of 1: its gusts come
/// as often, as strong and as shaped as the capture's, in a new order. Periodic when `wrap` (its
/// end cross-faded into its start).
pub fn resample(envelope: &[f64], frames: usize, fps: f64, wrap: bool, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = envelope.len();
    if n == 0 || frames == 0 {
        return vec![1.0; frames];
    }
    let block = ((BLOCK_S * fps).round() as usize).clamp(2, n.max(2)).min(n);
    let fade = ((FADE_S * fps).round() as usize).min(block / 2);
    let weight = |i: usize| 0.5 - 0.5 * (std::f64::consts::PI * (i as f64 + 0.5) / fade as f64).cos();
    let wanted = frames + if wrap { fade } else { 0 };
    let mut out: Vec<f64> = Vec::with_capacity(wanted + block);
    while out.len() < wanted {
        let start = rng.random_range(0..=n - block);
        let piece = &envelope[start..start + block];
        let overlap = if out.is_empty() { 0 } else { fade };
        let at = out.len() - overlap;
        for (i, v) in piece.iter().enumerate() {
            if i < overlap {
                let w = weight(i);
                out[at + i] = (1.0 - w) * out[at + i] + w * v;
            } else {
                out.push(*v);
            }
        }
    }
    if wrap && fade > 0 {
        // The tail's last stretch fades into the head.
        for i in 0..fade {
            let w = weight(i);
            out[i] = (1.0 - w) * out[frames + i] + w * out[i];
        }
    }
    out.truncate(frames);
    let mean = out.iter().sum::<f64>() / frames as f64;
    if mean > 0.0 { out.iter().map(|e| e / mean).collect() } else { vec![1.0; frames] }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// An envelope of a gust every `every` seconds, each rising over 1 s and falling over 2 s to
    /// a peak `peak` above a base of 1.
    fn gusty(seconds: f64, fps: f64, every: f64, peak: f64) -> Vec<f64> {
        (0..(seconds * fps) as usize)
            .map(|f| {
                let t = (f as f64 / fps) % every - 0.5 * every;
                let shape = |x: f64| 0.5 + 0.5 * (std::f64::consts::PI * x).cos();
                1.0 + peak
                    * if (-1.0..0.0).contains(&t) {
                        shape(-t)
                    } else if (0.0..2.0).contains(&t) {
                        shape(t / 2.0)
                    } else {
                        0.0
                    }
            })
            .collect()
    }

    #[test]
    fn gusts_are_measured_as_they_were_made() {
        let env = gusty(100.0, 30.0, 10.0, 2.0);
        let m = measure(&env, 30.0);
        assert_eq!(m.count, 10);
        assert!((m.rate_hz - 0.1).abs() < 1e-9);
        assert!((m.base - 1.0).abs() < 1e-9, "{m:?}");
        assert!((m.peak - 2.0).abs() < 0.01 && m.peak_spread < 0.01, "{m:?}");
        assert!((m.rise_s - 1.0).abs() < 0.1 && (m.fall_s - 2.0).abs() < 0.1, "{m:?}");
    }

    #[test]
    fn a_resampled_envelope_has_the_captures_gusts_in_a_new_order() {
        let env = gusty(60.0, 30.0, 10.0, 2.0);
        let mean = env.iter().sum::<f64>() / env.len() as f64;
        let capture: Vec<f64> = env.iter().map(|e| e / mean).collect();
        let made = resample(&capture, 30 * 600, 30.0, false, &mut ChaCha8Rng::seed_from_u64(3));
        assert!((made.iter().sum::<f64>() / made.len() as f64 - 1.0).abs() < 1e-9);
        let (a, b) = (measure(&capture, 30.0), measure(&made, 30.0));
        assert!((b.rate_hz / a.rate_hz - 1.0).abs() < 0.25, "{b:?} against {a:?}");
        assert!(((b.peak / b.base) / (a.peak / a.base) - 1.0).abs() < 0.15, "{b:?} against {a:?}");
        // Not the capture repeated: its 60 s do not come back whole.
        let first = &made[..capture.len()];
        assert!(first.iter().zip(&capture).any(|(p, q)| (p - q).abs() > 0.1));
        // Wrapped, its end leads into its start no more steeply than it steps inside.
        let looped = resample(&capture, 300, 30.0, true, &mut ChaCha8Rng::seed_from_u64(1));
        let largest = looped.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        assert!((looped[0] - looped[299]).abs() <= largest + 1e-12);
        let s = smooth(&[0.0, 0.0, 3.0, 0.0, 0.0], 1.0, false);
        assert!((s.iter().sum::<f64>() - 3.0).abs() < 0.3 && s[2] > s[1] && s[1] > s[0]);
    }
}
