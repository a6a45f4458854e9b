//! Following features through a clip: the frame-to-frame pyramidal LK step, its
//! forward-backward check, the template refinement, the loss rules, and the final choice of
//! complete, well-spread tracks.

use rayon::prelude::*;

use crate::track::detect::{Corner, keep_apart};
use crate::track::lk::{LkOptions, Scratch, track_point};
use crate::track::pyramid::{Plane, Pyramid};
use crate::track::refine::{RefineOptions, Template, Warp};

/// Why a feature stopped being tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// The Lucas-Kanade match failed (too little texture, or the window left the image).
    #[serde(rename = "matching")]
    Match,
    /// Tracking forward then back missed the start by more than the threshold.
    ForwardBackward,
    /// The template no longer fits: occluded, folded or turned away.
    Residual,
    /// The feature left the plant's mask.
    Background,
}

/// One feature being followed.
#[derive(Debug, Clone)]
pub struct Feature {
    pub id: usize,
    pub corner: Corner,
    pub positions: Vec<Option<[f32; 2]>>,
    pub lost: Option<(usize, Loss)>,
    template: Option<Template>,
    warp: Warp,
    bias: f32,
    /// How often the template was taken anew where the feature's appearance changed.
    pub reanchored: usize,
}

impl Feature {
    /// The frames it was tracked in.
    pub fn tracked_frames(&self) -> usize {
        self.positions.iter().flatten().count()
    }

    /// Whether it was tracked from the first frame and never lost.
    pub fn is_complete(&self) -> bool {
        self.lost.is_none() && self.positions.first().is_some_and(Option::is_some)
    }

    fn position(&self) -> (f32, f32) {
        let [x, y] = self.positions.last().copied().flatten().expect("only live features are stepped");
        (x, y)
    }
}

/// The choices of the frame-to-frame step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOptions {
    pub lk: LkOptions,
    /// Forward-backward threshold, pixels.
    pub fb_threshold: f32,
    /// `None` turns the template refinement off.
    pub refine: Option<RefineOptions>,
    /// Where the template no longer fits but the frame-to-frame match held both ways, take the
    /// template anew instead of dropping the feature: once fewer than this many features whose
    /// template has held are still followed (0: never). A clip whose leaves keep their
    /// appearance loses few features and is followed as before, at the same cost; one whose
    /// leaves turn and flutter keeps its features.
    pub reanchor_below: usize,
}

/// Starts a feature at each corner of frame 0; a corner whose window cannot serve as a
/// template is skipped when refinement is on.
pub fn start_features(corners: &[Corner], base: &Pyramid, frames: usize, o: &StepOptions) -> Vec<Feature> {
    start_features_at(corners, base, frames, 0, 0, o)
}

/// Starts a feature at each corner of frame `at` (`base` its pyramid), numbered from
/// `first_id`: `None` before that frame.
pub fn start_features_at(
    corners: &[Corner],
    base: &Pyramid,
    frames: usize,
    at: usize,
    first_id: usize,
    o: &StepOptions,
) -> Vec<Feature> {
    let level = &base.levels[0];
    corners
        .par_iter()
        .enumerate()
        .filter_map(|(k, &c)| {
            let template = match o.refine {
                Some(_) => Some(Template::take(&level.image, &level.dx, &level.dy, c.x, c.y, o.lk.half_window)?),
                None => None,
            };
            let mut positions = Vec::with_capacity(frames);
            positions.resize(at, None);
            positions.push(Some([c.x, c.y]));
            Some(Feature {
                id: first_id + k,
                corner: c,
                positions,
                lost: None,
                template,
                warp: Warp::at(c.x, c.y),
                bias: 0.0,
                reanchored: 0,
            })
        })
        .collect()
}

/// Moves every live feature from `prev` to `next` (frame `frame`), marking lost ones: the
/// frame-to-frame match of every feature (the profile's `track`), then the refinement of each
/// against its template (`refine`).
pub fn step_features(
    features: &mut [Feature],
    prev: &Pyramid,
    next: &Pyramid,
    on_plant: &(dyn Fn(f32, f32) -> bool + Sync),
    frame: usize,
    o: &StepOptions,
) {
    // Features found after the first frame do not count: they are what re-detection adds.
    let reanchor = o.reanchor_below > 0
        && features.iter().filter(|f| f.is_complete() && f.reanchored == 0).count() < o.reanchor_below;
    let matched: Vec<Option<Result<(f32, f32), Loss>>> = crate::profile::stage("track", || {
        features
            .par_iter()
            .map_init(Scratch::default, |scratch, f| f.lost.is_none().then(|| match_one(f, prev, next, o, scratch)))
            .collect()
    });
    crate::profile::stage("refine", || {
        features.par_iter_mut().zip(matched).for_each(|(f, matched)| {
            let Some(matched) = matched else {
                f.positions.push(None);
                return;
            };
            match matched.and_then(|to| refine_one(f, to, next, on_plant, o, reanchor)) {
                Ok(p) => f.positions.push(Some([p.0, p.1])),
                Err(loss) => {
                    f.lost = Some((frame, loss));
                    f.positions.push(None);
                }
            }
        })
    });
}

/// Where the live feature `f` moved from `prev` to `next`, checked forward and back.
fn match_one(
    f: &Feature,
    prev: &Pyramid,
    next: &Pyramid,
    o: &StepOptions,
    scratch: &mut Scratch,
) -> Result<(f32, f32), Loss> {
    let from = f.position();
    let to = track_point(prev, next, from, from, &o.lk, scratch).ok_or(Loss::Match)?;
    let back = track_point(next, prev, to, from, &o.lk, scratch).ok_or(Loss::ForwardBackward)?;
    if (back.0 - from.0).powi(2) + (back.1 - from.1).powi(2) > o.fb_threshold * o.fb_threshold {
        return Err(Loss::ForwardBackward);
    }
    Ok(to)
}

/// Where `f`, matched at `to` in `next`, lies by its template (its warp and bias kept); lost
/// where it no longer fits, or off the plant.
fn refine_one(
    f: &mut Feature,
    to: (f32, f32),
    next: &Pyramid,
    on_plant: &(dyn Fn(f32, f32) -> bool + Sync),
    o: &StepOptions,
    reanchor: bool,
) -> Result<(f32, f32), Loss> {
    let at = match (&f.template, &o.refine) {
        (Some(template), Some(ro)) => {
            let start = Warp { tx: to.0, ty: to.1, ..f.warp };
            let aligned = template.align(&next.levels[0].image, start, f.bias, ro);
            let fits = aligned.filter(|(warp, _, residual)| {
                let jump = (warp.tx - to.0).powi(2) + (warp.ty - to.1).powi(2);
                *residual <= ro.max_residual && jump <= (o.lk.half_window as f32 / 2.0).powi(2)
            });
            match fits {
                Some((warp, bias, _)) => {
                    f.warp = warp;
                    f.bias = bias;
                    (warp.tx, warp.ty)
                }
                // The leaf turned, blurred or went into shadow, but the frame-to-frame match held
                // both ways: the feature is not lost, its appearance changed. Its template is
                // taken anew where it is now.
                None if reanchor => {
                    let level = &next.levels[0];
                    let t = Template::take(&level.image, &level.dx, &level.dy, to.0, to.1, o.lk.half_window)
                        .ok_or(Loss::Residual)?;
                    f.template = Some(t);
                    f.warp = Warp::at(to.0, to.1);
                    f.bias = 0.0;
                    f.reanchored += 1;
                    to
                }
                None => return Err(Loss::Residual),
            }
        }
        _ => to,
    };
    if !on_plant(at.0, at.1) {
        return Err(Loss::Background);
    }
    Ok(at)
}

/// Chooses up to `n` tracks not in `still` (sorted ids of static structure), ids ascending:
/// first among the complete tracks whose template held over the whole clip, then, for the
/// places left, among the complete ones whose template was taken anew (a changed appearance
/// lets a track drift by a little each time), then among the partial ones tracked in at least
/// `least` frames, the longest first. Within each, the strongest first among those at least
/// `min_distance` apart at frame 0, then, if that leaves places, the remaining tracks farthest
/// from those already chosen, so the choice stays spread over the plant. `features` are in
/// strongest-first order; `size` is the image's.
pub fn choose_tracks(
    features: &[Feature],
    still: &[usize],
    n: usize,
    min_distance: f32,
    size: (usize, usize),
    least: usize,
) -> Vec<usize> {
    let eligible = |f: &&Feature| still.binary_search(&f.id).is_err();
    let complete = |anew: bool| -> Vec<&Feature> {
        features.iter().filter(eligible).filter(|f| f.is_complete() && (f.reanchored > 0) == anew).collect()
    };
    let mut partial: Vec<&Feature> =
        features.iter().filter(eligible).filter(|f| !f.is_complete() && f.tracked_frames() >= least).collect();
    partial.sort_by_key(|f| std::cmp::Reverse(f.tracked_frames()));
    let mut chosen: Vec<&Feature> = Vec::new();
    for pool in [complete(false), complete(true), partial] {
        spread_choice(&mut chosen, pool, n, min_distance, size.0, size.1);
    }
    let mut ids: Vec<usize> = chosen.iter().map(|f| f.id).collect();
    ids.sort_unstable();
    ids
}

/// Adds to `chosen`, up to `n` in all, features of `pool`: spaced at least `min_distance` from
/// each other and from those chosen, strongest first, then the farthest from every chosen one.
fn spread_choice<'a>(
    chosen: &mut Vec<&'a Feature>,
    pool: Vec<&'a Feature>,
    n: usize,
    min_distance: f32,
    width: usize,
    height: usize,
) {
    if chosen.len() >= n {
        return;
    }
    let d2 = min_distance * min_distance;
    let apart: Vec<&Feature> =
        pool.iter().copied().filter(|f| chosen.iter().all(|c| distance2(&f.corner, &c.corner) >= d2)).collect();
    let spaced = keep_apart(apart, |f| (f.corner.x, f.corner.y), min_distance, n - chosen.len(), width, height);
    chosen.extend(spaced);
    let mut rest: Vec<&Feature> = pool.into_iter().filter(|f| !chosen.iter().any(|c| c.id == f.id)).collect();
    let mut nearest: Vec<f32> = rest
        .iter()
        .map(|f| chosen.iter().map(|c| distance2(&f.corner, &c.corner)).fold(f32::INFINITY, f32::min))
        .collect();
    while chosen.len() < n && !rest.is_empty() {
        let best = (0..rest.len()).fold(0, |m, i| if nearest[i] > nearest[m] { i } else { m });
        let picked = rest.swap_remove(best);
        nearest.swap_remove(best);
        for (f, d) in rest.iter().zip(nearest.iter_mut()) {
            *d = d.min(distance2(&f.corner, &picked.corner));
        }
        chosen.push(picked);
    }
}

fn distance2(a: &Corner, b: &Corner) -> f32 {
    (a.x - b.x).powi(2) + (a.y - b.y).powi(2)
}

/// Whether the plant mask holds plant anywhere in the 3x3 neighbourhood of `(x, y)`: a feature
/// on a leaf's anti-aliased rim may round onto a background pixel.
pub fn near_plant(mask: &[u8], width: usize, height: usize, x: f32, y: f32) -> bool {
    let (cx, cy) = (x.round() as isize, y.round() as isize);
    (-1..=1).any(|oy| {
        (-1..=1).any(|ox| {
            let (px, py) = (cx + ox, cy + oy);
            px >= 0
                && py >= 0
                && (px as usize) < width
                && (py as usize) < height
                && mask[py as usize * width + px as usize] != 0
        })
    })
}

/// The luminance plane of a frame.
pub fn luma_plane(frame: &crate::footage::Frame) -> Plane {
    Plane::new(frame.width, frame.height, frame.luma())
}
