//! Stage 5, skeleton: from the hierarchy of groups to an animated 3D branch skeleton (the
//! paper's section 4), in scene units, Y up.
//!
//! In: `tracks.json` (the features and the plant's extent per frame) and `hierarchy.json` (the
//! dendrogram and its cuts). Out: a [`SkeletonFit`] per cut, made into the one skeleton model,
//! [`model::Skeleton`] (its levels of detail beside it), which [`crate::usd`] writes as UsdSkel
//! and [`json`] as `skeleton.json`. Start with [`model`]: every later stage reads only that. In
//! pipeline order: [`topology`] builds the tree of groups above a cut, [`fit`] places the groups
//! at every frame (terminal ellipses, depth, intermediate groups and their shifting coefficient
//! alpha: the paper's construction, `--rig paper`), [`animation`] turns the branches into
//! fixed-length joints with rotation curves; by default [`rig`] then fits the joints' points and
//! turns to the tracks themselves, from that start. [`skeleton_from_fits`] gathers the cuts into
//! one model; [`picture`] draws a fit over the first frame; [`report`] measures how much of the
//! footage's motion the rig reproduces.
//!
//! Image to scene: pixels scale by `plant height / the foreground's height in pixels` (medians
//! over frames); X is image x less the base's, Y is the base's image y less image y (image y
//! points down), Z is the depth, towards the camera.

pub mod animation;
pub mod fit;
pub mod picture;
pub mod plane_edits;
pub mod rig;
pub mod topology;

use nalgebra::{Vector2, Vector3};

use crate::cluster::hierarchy::{CutLabels, Hierarchy};
use crate::error::{Error, Result, option_ref};
pub use crate::model::{Depth, Joint, JointKind, Skeleton, Transform};
use crate::skeleton::animation::{Animation, PlaneEdit, animate, name_joints};
use crate::skeleton::fit::{Ellipse, ellipse, ellipsoid_depth, fit_alphas, initial_positions, sides};
use crate::skeleton::topology::{Node, NodeKind, build_tree, terminals};
use crate::track::Tracks;

/// How the joints are placed and moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Rig {
    /// Points and angles fitted so the features, carried by the rig, reproduce their tracks
    /// ([`rig`]).
    Fitted,
    /// The paper's: groups at their centroids, intermediate nodes shifted by alpha, rotations
    /// from each branch's direction ([`fit`], [`animation::animate`]).
    Paper,
}

/// The choices of the skeleton stage.
#[derive(Debug, Clone, PartialEq)]
pub struct SkeletonOptions {
    pub rig: Rig,
    pub depth: Depth,
    /// The trunk base in the image, pixels; by default the bottom centre of the foreground.
    pub base_px: Option<[f64; 2]>,
    /// The plant's height in scene units (metres).
    pub plant_height: f64,
    /// Whether to fit the shifting coefficient (off only to measure what it brings).
    pub fit_alpha: bool,
    pub plane_edits: Vec<PlaneEdit>,
}

impl Default for SkeletonOptions {
    fn default() -> Self {
        Self {
            rig: Rig::Fitted,
            depth: Depth::Auto,
            base_px: None,
            plant_height: 0.5,
            fit_alpha: true,
            plane_edits: Vec::new(),
        }
    }
}

/// The skeleton fitted to one cut: the group tree, where its groups sit at every frame, and
/// the joints animated from them.
#[derive(Debug, Clone)]
pub struct SkeletonFit {
    pub groups: usize,
    pub nodes: Vec<Node>,
    /// Each node's alpha (intermediate nodes only).
    pub alphas: Vec<Option<f64>>,
    /// `[node][frame]` positions after the alpha fit, before the lengths are fixed: image
    /// pixels and depth (pixels, towards the camera; 0 with `--depth plane`).
    pub fitted_px: Vec<Vec<Vector3<f64>>>,
    /// `[node][frame]` ellipses of the terminal groups.
    pub ellipses: Vec<Vec<Option<Ellipse>>>,
    pub units_per_pixel: f64,
    pub base_px: [f64; 2],
    pub animation: Animation,
    /// The clustered features' positions at frame 0 in scene units, with their terminal node:
    /// the replica's points (the paper's rig shifts them with their group onto its tip joint;
    /// the fitted rig carries them where they are).
    pub replica: Vec<(usize, Vec<Vector3<f64>>)>,
}

/// The clip-wide frame: where the base is and how large a pixel is.
fn base_and_units_per_pixel(tracks: &Tracks, o: &SkeletonOptions) -> Result<([f64; 2], f64)> {
    let median = |mut v: Vec<f64>| -> Option<f64> {
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        Some(v[v.len() / 2])
    };
    let extents: Vec<_> = tracks.plant_extent.iter().flatten().collect();
    let base = match o.base_px {
        Some(b) => b,
        None => match (
            median(extents.iter().map(|e| e.base[0] as f64).collect()),
            median(extents.iter().map(|e| e.base[1] as f64).collect()),
        ) {
            (Some(x), Some(y)) => [x, y],
            _ => {
                return Err(Error::invalid(
                    "tracks",
                    format!("no frame has a plant mask to find the trunk base in; give {} X,Y", option_ref("base_px")),
                ));
            }
        },
    };
    let height_px = median(extents.iter().map(|e| base[1] - e.top as f64).collect())
        .ok_or_else(|| Error::invalid("tracks", "no frame has a plant mask to measure the plant's height in"))?;
    if height_px.is_nan() || height_px < 1.0 {
        return Err(Error::invalid(
            "skeleton",
            format!("the plant is {height_px:.1} px tall above the base: check {}", option_ref("base_px")),
        ));
    }
    if !(o.plant_height > 0.0 && o.plant_height.is_finite()) {
        return Err(Error::option("plant_height", format!("{} is not a height", o.plant_height)));
    }
    Ok((base, o.plant_height / height_px))
}

/// Checks that `hierarchy` was made from `tracks`, and returns the clustered features'
/// stabilised positions `[feature][frame]`, `None` where a partial track was not tracked.
fn clustered_paths(tracks: &Tracks, hierarchy: &Hierarchy) -> Result<Vec<Vec<Option<Vector2<f64>>>>> {
    let mismatch = |what: String| Error::invalid("hierarchy.json", format!("does not match tracks.json: {what}"));
    if (hierarchy.width, hierarchy.height, hierarchy.frames) != (tracks.width, tracks.height, tracks.frames) {
        return Err(mismatch(format!(
            "{}x{} over {} frames against {}x{} over {}",
            hierarchy.width, hierarchy.height, hierarchy.frames, tracks.width, tracks.height, tracks.frames
        )));
    }
    let by_id = Tracks::by_id(tracks.usable_tracks());
    hierarchy
        .features
        .iter()
        .map(|id| {
            let t = by_id.get(id).ok_or_else(|| mismatch(format!("feature {id} is not a usable track there")))?;
            Ok(tracks.stabilized(t).iter().map(|p| p.map(|[x, y]| Vector2::new(x as f64, y as f64))).collect())
        })
        .collect()
}

/// Fills the frames a partial track of a group was not tracked in: from the nearest frame it
/// was tracked in before (or, for a track found after the first frame, after), it is carried by
/// the least-squares similarity that takes the group's features tracked at both frames from one
/// to the other (held where none is).
fn fill_gaps(paths: &mut [Vec<Option<Vector2<f64>>>], members: &[usize]) {
    use crate::similarity::Similarity;
    let frames = paths.first().map_or(0, Vec::len);
    let observed: Vec<Vec<Option<Vector2<f64>>>> = members.iter().map(|&g| paths[g].clone()).collect();
    for (k, &f) in members.iter().enumerate() {
        let tracked = |s: usize| observed[k][s].is_some();
        for t in (0..frames).filter(|&t| !tracked(t)) {
            let before = (0..t).rev().find(|&s| tracked(s));
            let Some(s) = before.or_else(|| (t + 1..frames).find(|&s| tracked(s))) else { continue };
            let (from, to): (Vec<[f64; 2]>, Vec<[f64; 2]>) = observed
                .iter()
                .filter_map(|p| match (p[s], p[t]) {
                    (Some(a), Some(b)) => Some(([a.x, a.y], [b.x, b.y])),
                    _ => None,
                })
                .unzip();
            let last = observed[k][s].expect("found tracked");
            let q = Similarity::fit(&from, &to).unwrap_or(Similarity::IDENTITY).apply([last.x, last.y]);
            paths[f][t] = Some(Vector2::new(q[0], q[1]));
        }
    }
}

/// Builds the skeleton of `cut` (one of `hierarchy.cuts`).
pub fn build_skeleton(
    tracks: &Tracks,
    hierarchy: &Hierarchy,
    cut: &CutLabels,
    o: &SkeletonOptions,
) -> Result<SkeletonFit> {
    let observed = clustered_paths(tracks, hierarchy)?;
    let mut tracked = observed.clone();
    let n = tracked.len();
    let frames = tracks.frames;
    let nodes = build_tree(&hierarchy.linkage, n, cut.groups, &cut.labels)?;
    for node in &nodes {
        if let NodeKind::Terminal { features, .. } = &node.kind {
            fill_gaps(&mut tracked, features);
        }
    }
    let paths: Vec<Vec<Vector2<f64>>> =
        tracked.iter().map(|p| p.iter().map(|q| q.unwrap_or_else(Vector2::zeros)).collect()).collect();
    let (base_px, units_per_pixel) = base_and_units_per_pixel(tracks, o)?;
    let ellipses = terminal_ellipses(&nodes, &paths, frames);
    let depth = match o.depth {
        Depth::Plane => None,
        Depth::Auto => Some(crate::profile::stage("depth", || ellipse_depths(&nodes, &ellipses, &paths, frames))),
    };
    let base = Vector3::new(base_px[0], base_px[1], 0.0);
    let mut image = initial_positions(&nodes, &ellipses, depth.as_deref(), base, frames);
    let alphas = if o.fit_alpha { fit_alphas(&nodes, &mut image) } else { vec![None; nodes.len()] };
    // The fitted rig starts from the alpha fit's points but has no alpha of its own.
    let alphas = match o.rig {
        Rig::Paper => alphas,
        Rig::Fitted => vec![None; nodes.len()],
    };
    let to_scene = |p: &Vector3<f64>| {
        Vector3::new((p.x - base_px[0]) * units_per_pixel, (base_px[1] - p.y) * units_per_pixel, p.z * units_per_pixel)
    };
    let named = name_joints(&nodes);
    let (animation, image, replica_shift, relief) = match o.rig {
        Rig::Paper => {
            let world: Vec<Vec<Vector3<f64>>> = image.iter().map(|path| path.iter().map(to_scene).collect()).collect();
            let animation = animate(&nodes, named, &world, &o.plane_edits)?;
            let shift = tip_shifts(&animation, &world, nodes.len());
            (animation, image, shift, vec![0.0; paths.len()])
        }
        Rig::Fitted => {
            let scene = |p: Vector2<f64>| to_scene(&Vector3::new(p.x, p.y, 0.0)).xy();
            let seen: Vec<Vec<Option<Vector2<f64>>>> =
                observed.iter().map(|path| path.iter().map(|p| p.map(scene)).collect()).collect();
            let rest: Vec<Vector2<f64>> = paths.iter().map(|p| scene(p[0])).collect();
            let guess: Vec<Vector2<f64>> = image.iter().map(|p| to_scene(&p[0]).xy()).collect();
            let depth: Vec<f64> = image.iter().map(|p| p[0].z * units_per_pixel).collect();
            let depth = (o.depth == Depth::Auto).then_some(depth.as_slice());
            let fitted = crate::profile::stage("rig", || {
                rig::fit_rig(&nodes, &seen, &rest, Vector2::zeros(), &guess, depth, o.plant_height)
            });
            let relief: Vec<f64> = fitted.relief.iter().map(|z| z / units_per_pixel).collect();
            let (animation, image) = rig::animate_fitted(&nodes, named, fitted, &o.plane_edits)?;
            let to_pixels = |p: &Vector3<f64>| {
                Vector3::new(
                    p.x / units_per_pixel + base_px[0],
                    base_px[1] - p.y / units_per_pixel,
                    p.z / units_per_pixel,
                )
            };
            let image = image.iter().map(|path| path.iter().map(to_pixels).collect()).collect();
            (animation, image, vec![Vector3::zeros(); nodes.len()], relief)
        }
    };
    let replica = nodes
        .iter()
        .enumerate()
        .filter_map(|(i, node)| match &node.kind {
            NodeKind::Terminal { features, .. } => {
                let z = image[i][0].z;
                Some((
                    i,
                    features
                        .iter()
                        .map(|&f| {
                            to_scene(&Vector3::new(paths[f][0].x, paths[f][0].y, z + relief[f])) + replica_shift[i]
                        })
                        .collect(),
                ))
            }
            _ => None,
        })
        .collect();
    Ok(SkeletonFit {
        groups: cut.groups,
        fitted_px: image,
        nodes,
        alphas,
        ellipses,
        units_per_pixel,
        base_px,
        animation,
        replica,
    })
}

/// Each terminal node's 95% ellipse of its features at every frame (`None` for other nodes).
fn terminal_ellipses(nodes: &[Node], paths: &[Vec<Vector2<f64>>], frames: usize) -> Vec<Vec<Option<Ellipse>>> {
    let mut ellipses = vec![vec![None; frames]; nodes.len()];
    for (i, node) in nodes.iter().enumerate() {
        if let NodeKind::Terminal { features, .. } = &node.kind {
            for (t, e) in ellipses[i].iter_mut().enumerate() {
                *e = Some(ellipse(features.iter().map(|&f| paths[f][t])));
            }
        }
    }
    ellipses
}

/// Each terminal node's depth at every frame (`node * frames + t`), from where its ellipse's
/// centre lies on the ellipsoid of all the features, on its side of the plant (0 for others).
fn ellipse_depths(
    nodes: &[Node],
    ellipses: &[Vec<Option<Ellipse>>],
    paths: &[Vec<Vector2<f64>>],
    frames: usize,
) -> Vec<f64> {
    let mut d = vec![0.0; nodes.len() * frames];
    let global: Vec<Ellipse> = (0..frames).map(|t| ellipse(paths.iter().map(|p| p[t]))).collect();
    for (node, side) in sides(&terminals(nodes)) {
        for t in 0..frames {
            let c = ellipses[node][t].expect("terminal").centre;
            d[node * frames + t] = side * ellipsoid_depth(&global[t], &c);
        }
    }
    d
}

/// How far each node's replica points move onto its tip joint at the first frame (the paper's
/// rig: the points move with their group), from the node's position `world[node][0]`.
fn tip_shifts(animation: &Animation, world: &[Vec<Vector3<f64>>], nodes: usize) -> Vec<Vector3<f64>> {
    (0..nodes)
        .map(|i| {
            match (0..animation.joints.len())
                .position(|k| animation.joints[k].kind == JointKind::Tip && animation.nodes[k] == i)
            {
                Some(tip) => animation.world[0][tip].translation - world[i][0],
                None => Vector3::zeros(),
            }
        })
        .collect()
}

/// The summed standard deviation over the clip of the branch lengths of the fit (before the
/// lengths are fixed), pixels: what the alpha fit lowers.
pub fn summed_length_deviation(s: &SkeletonFit) -> f64 {
    s.nodes
        .iter()
        .enumerate()
        .filter_map(|(i, n)| n.parent.map(|p| fit::length_deviation(&s.fitted_px[i], &s.fitted_px[p])))
        .sum()
}

/// How many joints the skeleton of a cut into `groups` terminal groups has.
pub fn joint_count(hierarchy: &Hierarchy, cut: &CutLabels) -> Result<usize> {
    let nodes = build_tree(&hierarchy.linkage, hierarchy.features.len(), cut.groups, &cut.labels)?;
    Ok(name_joints(&nodes).joints.len())
}

/// The cuts of `hierarchy` whose skeletons have at most `max_joints` joints: the chosen cut
/// coarsened (one merge at a time) until it fits, then the levels of detail that fit.
pub fn cuts_within(hierarchy: &Hierarchy, max_joints: usize) -> Result<Vec<CutLabels>> {
    let n = hierarchy.features.len();
    let merges = hierarchy.merges();
    let mut chosen = None;
    for groups in (2..=hierarchy.cuts[0].groups).rev() {
        let cut = CutLabels { groups, labels: crate::cluster::cut::cut_into_groups(&merges, n, groups)? };
        if joint_count(hierarchy, &cut)? <= max_joints {
            chosen = Some(cut);
            break;
        }
    }
    let chosen = chosen.ok_or_else(|| {
        Error::option("max_joints", format!("{max_joints} joints is fewer than the coarsest skeleton's (two groups)"))
    })?;
    let mut cuts = vec![chosen];
    for cut in &hierarchy.cuts[1..] {
        if cuts.iter().all(|c| c.groups != cut.groups) && joint_count(hierarchy, cut)? <= max_joints {
            cuts.push(cut.clone());
        }
    }
    Ok(cuts)
}

/// The `lod` variant name of a cut into `groups` terminal groups.
pub fn variant_name(groups: usize) -> String {
    format!("groups{groups}")
}

/// The skeleton model of the fit `s`, its joints carrying what the fit knows of them (terminal
/// labels, alphas, image positions, ellipses, replica points).
pub fn skeleton_from_fit(s: &SkeletonFit, fps: f64, start_time_code: i64, depth: Depth) -> Skeleton {
    let a = &s.animation;
    let joints = a
        .joints
        .iter()
        .zip(&a.nodes)
        .map(|(j, &node)| {
            let at = match j.kind {
                JointKind::Branch => s.nodes[node].parent.expect("a branch has a parent"),
                JointKind::Tip => node,
            };
            let tip = j.kind == JointKind::Tip;
            Joint {
                terminal_label: match &s.nodes[node].kind {
                    NodeKind::Terminal { label, .. } => Some(*label),
                    _ => None,
                },
                alpha: if tip { None } else { s.alphas[node] },
                image_positions: s.fitted_px[at].iter().map(|p| [p.x, p.y]).collect(),
                ellipses: tip.then(|| {
                    s.ellipses[node]
                        .iter()
                        .flatten()
                        .map(|e| [e.centre.x, e.centre.y, e.semi_axes[0], e.semi_axes[1], e.angle])
                        .collect()
                }),
                replica_points: if tip {
                    s.replica
                        .iter()
                        .find(|(n, _)| *n == node)
                        .map(|(_, points)| points.iter().map(|p| [p.x, p.y, p.z]).collect())
                } else {
                    None
                },
                ..j.clone()
            }
        })
        .collect();
    Skeleton {
        fps,
        start_time_code,
        scene_units_per_pixel: s.units_per_pixel,
        base_px: s.base_px,
        depth,
        groups: s.groups,
        variant: variant_name(s.groups),
        joints,
        rest_transforms: a.local[0].clone(),
        bind_transforms: a.world[0].clone(),
        local: a.local.clone(),
        cycle: None,
        levels_of_detail: Vec::new(),
    }
}

/// The skeleton model of several fits of one clip: the first the default level of detail, the
/// others its `levels_of_detail`.
pub fn skeleton_from_fits(fits: &[SkeletonFit], fps: f64, start_time_code: i64, depth: Depth) -> Skeleton {
    let mut skeleton = skeleton_from_fit(&fits[0], fps, start_time_code, depth);
    skeleton.levels_of_detail = fits[1..].iter().map(|s| skeleton_from_fit(s, fps, start_time_code, depth)).collect();
    skeleton
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lost_feature_is_carried_by_its_groups_motion() {
        // Four points of one group turning by 0.05 rad a frame about (10, 10) and drifting
        // right; the last is lost after frame 1.
        let start = [[0.0, 0.0], [20.0, 0.0], [0.0, 20.0], [20.0, 20.0]];
        let at = |p: [f64; 2], t: usize| {
            let (c, s) = ((0.05 * t as f64).cos(), (0.05 * t as f64).sin());
            let (x, y) = (p[0] - 10.0, p[1] - 10.0);
            Vector2::new(10.0 + c * x - s * y + t as f64, 10.0 + s * x + c * y)
        };
        let mut paths: Vec<Vec<Option<Vector2<f64>>>> =
            start.iter().map(|&p| (0..5).map(|t| Some(at(p, t))).collect()).collect();
        paths[3][2..].iter_mut().for_each(|p| *p = None);
        fill_gaps(&mut paths, &[0, 1, 2, 3]);
        for (t, p) in paths[3].iter().enumerate().skip(2) {
            let filled = p.unwrap();
            assert!((filled - at(start[3], t)).norm() < 1e-9, "frame {t}: {filled:?}");
        }
    }
}
