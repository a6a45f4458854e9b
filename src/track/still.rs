//! Static structure: features whose motion over the clip stays within the tracking noise (a
//! window frame, a post, the ground) carry no wind, and are kept out of the clustering and the
//! rig.
//!
//! The noise is measured from the tracks themselves: a still point's position jitters by the
//! tracker's noise alone, sigma per axis, so its second differences `p(t+1) - 2 p(t) + p(t-1)`
//! have a Rayleigh-distributed length of scale `sigma sqrt(6)`, whose median is
//! `sigma sqrt(6) sqrt(2 ln 2)`. Each complete track's median second-difference length gives
//! one estimate; the clip's noise is the 25th percentile of them (robust while a quarter of the
//! tracks or more are still or slow; moving tracks only raise it). A track is still when the
//! 95th percentile of its distance from its median position is below [`STILL_SIGMAS`] noise
//! sigmas, or below [`STILL_FLOOR_PX`]: a still point's 95th percentile is 2.45 sigmas.
//!
//! In: the complete features' paths. Out: the noise level and which features are still.

/// How many noise sigmas of motion a still feature stays within.
pub const STILL_SIGMAS: f64 = 4.0;
/// Motion below this many pixels carries no usable wind, whatever the noise.
pub const STILL_FLOOR_PX: f64 = 0.5;

/// The tracks' noise level and the still ones among them.
#[derive(Debug, Clone, PartialEq)]
pub struct Stillness {
    /// The tracking noise, pixels per axis.
    pub noise_px: f64,
    /// The motion below which a track is still, pixels.
    pub threshold_px: f64,
    /// Per path given, whether it is still.
    pub still: Vec<bool>,
}

use crate::numeric::percentile;

/// Measures the noise of `paths` (each a track's positions, pixels, `None` where it was not
/// tracked) and which of them are still. A path with fewer than 3 consecutive tracked frames
/// has no second differences: it gives no noise estimate and is not still.
pub fn find_still(paths: &[Vec<Option<[f32; 2]>>]) -> Stillness {
    let scale = 6f64.sqrt() * (2.0 * 2f64.ln()).sqrt();
    let second_differences = |p: &Vec<Option<[f32; 2]>>| -> Vec<f64> {
        p.windows(3)
            .filter_map(|w| {
                let (a, b, c) = (w[0]?, w[1]?, w[2]?);
                let x = c[0] as f64 - 2.0 * b[0] as f64 + a[0] as f64;
                let y = c[1] as f64 - 2.0 * b[1] as f64 + a[1] as f64;
                Some(x.hypot(y))
            })
            .collect()
    };
    let mut per_track: Vec<f64> = paths
        .iter()
        .filter_map(|p| {
            let mut d = second_differences(p);
            (!d.is_empty()).then(|| percentile(&mut d, 0.5) / scale)
        })
        .collect();
    if per_track.is_empty() {
        return Stillness { noise_px: 0.0, threshold_px: STILL_FLOOR_PX, still: vec![false; paths.len()] };
    }
    let noise_px = percentile(&mut per_track, 0.25);
    let threshold_px = (STILL_SIGMAS * noise_px).max(STILL_FLOOR_PX);
    let still = paths
        .iter()
        .map(|p| {
            let seen: Vec<[f32; 2]> = p.iter().flatten().copied().collect();
            if seen.len() < 3 {
                return false;
            }
            let median = |k: usize| {
                let mut v: Vec<f64> = seen.iter().map(|q| q[k] as f64).collect();
                percentile(&mut v, 0.5)
            };
            let (mx, my) = (median(0), median(1));
            let mut d: Vec<f64> = seen.iter().map(|q| (q[0] as f64 - mx).hypot(q[1] as f64 - my)).collect();
            percentile(&mut d, 0.95) < threshold_px
        })
        .collect();
    Stillness { noise_px, threshold_px, still }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jittering_point_is_still_and_a_swaying_one_is_not() {
        // Deterministic jitter of about 0.1 px for the still point; a 3 px sway for the other.
        let jitter = |t: usize| ((t * 7919 % 101) as f32 / 100.0 - 0.5) * 0.35;
        let still: Vec<[f32; 2]> = (0..60).map(|t| [50.0 + jitter(t), 40.0 + jitter(t + 13)]).collect();
        let sway: Vec<[f32; 2]> =
            (0..60).map(|t| [80.0 + 3.0 * (t as f32 / 6.0).sin() + jitter(t + 5), 30.0 + jitter(t + 29)]).collect();
        let some = |p: &[[f32; 2]]| p.iter().copied().map(Some).collect::<Vec<_>>();
        // A partial track: still over the frames it was tracked in.
        let mut partial = some(&still);
        partial[40..].iter_mut().for_each(|p| *p = None);
        let s = find_still(&[some(&still), some(&still), some(&sway), partial]);
        assert_eq!(s.still, [true, true, false, true]);
        assert!(s.noise_px > 0.02 && s.noise_px < 0.2, "{}", s.noise_px);
        assert_eq!(find_still(&[some(&still[..2])]).still, [false]);
    }
}
