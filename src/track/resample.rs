//! Time as the footage has it: tracks of unevenly spaced frames (dropped frames, a variable
//! frame rate) resampled to a constant rate over the filmed duration, so that every later stage,
//! and the animation it writes, plays the motion as fast as it was filmed.
//!
//! Each output frame `k` stands at time `k / fps`; a feature's position there is the linear
//! blend of its positions at the two source frames around that time (`None` where either is),
//! and the plant's extent is the nearer source frame's. In: the tracks of the source frames and
//! their time stamps. Out: the tracks at the constant rate, `source_times` recording the stamps.

use crate::similarity::Similarity;
use crate::track::{Lost, Track, Tracks};

/// The source frames around time `t` of `times` (ascending, from 0) and the blend weight of the
/// later one.
fn bracket(times: &[f64], t: f64) -> (usize, usize, f64) {
    let after = times.partition_point(|&s| s <= t).clamp(1, times.len() - 1);
    let (a, b) = (after - 1, after);
    let span = times[b] - times[a];
    let w = if span > 0.0 { ((t - times[a]) / span).clamp(0.0, 1.0) } else { 0.0 };
    (a, b, w)
}

/// `tracks` (of the frames stamped `times`, seconds from the first) resampled to `tracks.fps`.
pub fn to_constant_rate(tracks: Tracks, times: &[f64]) -> Tracks {
    if times.len() < 2 || times.len() != tracks.frames {
        return tracks;
    }
    let duration = times[times.len() - 1];
    let frames = (duration * tracks.fps).round() as usize + 1;
    let at: Vec<(usize, usize, f64)> = (0..frames).map(|k| bracket(times, k as f64 / tracks.fps)).collect();
    let features = tracks
        .features
        .into_iter()
        .map(|t| {
            let positions: Vec<Option<[f32; 2]>> = at
                .iter()
                .map(|&(a, b, w)| match (t.positions[a], t.positions[b]) {
                    (Some(p), Some(q)) => {
                        let w = w as f32;
                        Some([p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1])])
                    }
                    (Some(p), None) if w == 0.0 => Some(p),
                    _ => None,
                })
                .collect();
            let lost =
                t.lost.map(|l| Lost { frame: positions.iter().position(Option::is_none).unwrap_or(frames), ..l });
            Track { positions, lost, ..t }
        })
        .collect();
    let plant_extent =
        at.iter().map(|&(a, b, w)| if w < 0.5 { tracks.plant_extent[a] } else { tracks.plant_extent[b] }).collect();
    // The camera's motion blends as its parameters do (small motions between frames).
    let camera = tracks.camera.as_ref().map(|c| {
        at.iter()
            .map(|&(a, b, w)| {
                let (p, q): ([f64; 4], [f64; 4]) = (c[a].into(), c[b].into());
                Similarity::from(std::array::from_fn::<f64, 4, _>(|k| p[k] + w * (q[k] - p[k])))
            })
            .collect()
    });
    Tracks { frames, plant_extent, features, camera, source_times: Some(times.to_vec()), ..tracks }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::LossCounts;

    #[test]
    fn dropped_frames_are_filled_in_at_their_time() {
        // Frames at 0, 0.1, 0.4, 0.5 s (two dropped after 0.1), a point moving 10 px a second.
        let times = [0.0, 0.1, 0.4, 0.5];
        let track = Track {
            id: 0,
            positions: times.iter().map(|t| Some([10.0 * *t as f32, 5.0])).collect(),
            lost: None,
            still: false,
            reanchored: 0,
        };
        let tracks = Tracks {
            format: crate::track::FORMAT.into(),
            version: 1,
            width: 20,
            height: 10,
            fps: 10.0,
            first_frame: 0,
            frames: 4,
            requested: 1,
            candidates: 1,
            complete: 1,
            losses: LossCounts::default(),
            plant_extent: vec![None; 4],
            noise_px: 0.0,
            still: 0,
            source_times: None,
            coverage: 0.5,
            redetected: 0,
            camera_rms_px: 0.0,
            camera_references: 0,
            camera: None,
            features: vec![track],
        };
        let r = to_constant_rate(tracks, &times);
        assert_eq!(r.frames, 6, "0.5 s at 10 frames a second");
        for (k, p) in r.features[0].positions.iter().enumerate() {
            assert!((p.unwrap()[0] - k as f32).abs() < 1e-5, "frame {k}: {p:?}");
        }
        assert_eq!(r.source_times.as_deref(), Some(&times[..]));
    }
}
