//! Frames made ready for tracking, ahead of it: decoded on a thread of their own, then masked
//! and turned into grey pyramids a batch at a time on the rayon workers, while the tracking loop
//! follows the features of the frame before.

use crate::error::Result;
use crate::mask::{self, Masker};
use crate::profile::Recorder;
use crate::track::pyramid::Pyramid;
use crate::track::tracks::luma_plane;
use crate::track::{Stabilize, TrackOptions};

/// A frame made ready for tracking: its pyramid and its plant mask; for the first frame, also
/// where the plant may be, to keep the camera's references off it.
pub(super) struct Prepared {
    pub pyramid: Pyramid,
    pub mask: Vec<u8>,
    pub extent: Option<mask::PlantExtent>,
    pub may_be_plant: Option<Vec<u8>>,
}

/// Masks `frame` and builds its pyramid, on a thread beside the tracking (timed by `recorder`).
fn prepare(frame: &crate::footage::Frame, masker: &Masker, o: &TrackOptions, recorder: &Recorder) -> Result<Prepared> {
    let (plant, extent, may_be_plant) = recorder.alongside("mask", || -> Result<_> {
        let plant = masker.mask(frame, o.mask.clean_radius)?;
        let extent = mask::plant_extent(&plant, frame.width);
        let may_be_plant =
            (frame.index == 0 && o.stabilize == Stabilize::Auto).then(|| masker.may_be_plant(frame)).transpose()?;
        Ok((plant, extent, may_be_plant))
    })?;
    let min_size = 2 * o.step.lk.half_window + 3;
    let pyramid = recorder.alongside("pyramid", || Pyramid::build(luma_plane(frame), o.levels, min_size));
    Ok(Prepared { pyramid, mask: plant, extent, may_be_plant })
}

/// Decodes and prepares `frames` (grey pyramid, mask) a batch at a time, in parallel, ahead of
/// the tracking loop, which takes them in order from `sender`'s channel.
pub(super) fn decode_ahead(
    mut frames: impl Iterator<Item = Result<crate::footage::Frame>>,
    sender: &std::sync::mpsc::SyncSender<Result<Prepared>>,
    masker: &Masker,
    o: &TrackOptions,
    recorder: &Recorder,
) {
    use rayon::prelude::*;
    let batch = rayon::current_num_threads();
    loop {
        let chunk: Vec<Result<crate::footage::Frame>> = frames.by_ref().take(batch).collect();
        if chunk.is_empty() {
            break;
        }
        let prepared: Vec<Result<Prepared>> =
            chunk.into_par_iter().map(|f| f.and_then(|f| prepare(&f, masker, o, recorder))).collect();
        for p in prepared {
            if sender.send(p).is_err() {
                return;
            }
        }
    }
}
