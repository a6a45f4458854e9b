//! `hierarchy.json`: the clustered features, the dendrogram, its cuts and the chosen terminal
//! groups, and [`cluster_features`], which makes it from the tracked features.

use serde::{Deserialize, Serialize};

use crate::cluster::cut::{Choice, choose_group_count, cut_at_height, cut_into_groups};
use crate::cluster::distance::{Composite, Paths, compute_distances};
use crate::cluster::linkage::{Linkage, compute_linkage};
use crate::error::Result;

/// The identifier in `hierarchy.json`'s `format` field.
pub const FORMAT: &str = "windcap-hierarchy";

/// How the terminal groups are chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cut {
    /// This many groups.
    Groups(usize),
    /// Every merge up to this height.
    Height(f64),
    /// As many groups, within `min..=max`, as splits explain motion (`cut::choose_group_count`).
    Auto { min: usize, max: usize },
}

/// The distance between two features' tracks, as the user chooses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distance {
    /// The change of the pair's distance from its clip mean times the velocity angle.
    Rigid,
    /// Position times velocity angle (the paper's).
    Product,
    /// Position plus velocity angle.
    Sum,
    /// Position alone.
    Position,
    /// The rigid distance's affinity times the trajectories' self-expression and shape
    /// interaction, in a spectral embedding ([`crate::cluster::subspace`]): rigid parts turning
    /// in depth. Its distance terms and outlier frames are the rigid variant's.
    Subspace,
}

impl Distance {
    /// The composite distance pass this distance starts from.
    pub fn terms(self) -> Composite {
        match self {
            Distance::Rigid | Distance::Subspace => Composite::Rigid,
            Distance::Product => Composite::Product,
            Distance::Sum => Composite::Sum,
            Distance::Position => Composite::Position,
        }
    }
}

/// The choices of the cluster stage.
#[derive(Debug, Clone, PartialEq)]
pub struct ClusterOptions {
    pub distance: Distance,
    pub linkage: Linkage,
    /// Frames further than this many standard deviations from the mean are rejected.
    pub reject_sigmas: f64,
    pub cut: Cut,
    /// Further group counts to keep as levels of detail.
    pub lod: Vec<usize>,
    /// Where to write the condensed distance matrix before the linkage consumes it.
    pub save_distances: Option<std::path::PathBuf>,
}

/// The fewest and most groups the automatic cut may choose by default.
pub const AUTO_GROUPS: (usize, usize) = (3, 16);

impl Default for ClusterOptions {
    fn default() -> Self {
        Self {
            distance: Distance::Rigid,
            linkage: Linkage::Ward,
            reject_sigmas: 2.0,
            cut: Cut::Auto { min: AUTO_GROUPS.0, max: AUTO_GROUPS.1 },
            lod: Vec::new(),
            save_distances: None,
        }
    }
}

/// One cut of the dendrogram.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CutLabels {
    pub groups: usize,
    /// A group per feature, aligned with `features`, numbered by first appearance.
    pub labels: Vec<usize>,
}

/// The hierarchy of a clip's features, as written to `hierarchy.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Hierarchy {
    pub format: String,
    pub version: u32,
    pub width: usize,
    pub height: usize,
    pub frames: usize,
    pub distance: Distance,
    pub linkage_method: Linkage,
    /// The feature ids clustered (the complete tracks of `tracks.json`), in order.
    pub features: Vec<usize>,
    /// Velocity frames kept (frame t is the step from t to t + 1).
    pub inlier_frames: Vec<usize>,
    pub rejected_frames: Vec<usize>,
    /// Each velocity frame's mean composite distance over all pairs.
    pub frame_means: Vec<f64>,
    /// `n - 1` rows `[a, b, height, count]` in SciPy's convention.
    pub linkage: Vec<(usize, usize, f64, usize)>,
    /// The chosen cut first, then the levels of detail, coarsest first.
    pub cuts: Vec<CutLabels>,
    /// The chosen cut's labels, aligned with `features`.
    pub terminal_labels: Vec<usize>,
    /// The height of the cut-off line.
    pub cut_height: f64,
    /// Why the cut has its number of groups.
    pub cut_reason: String,
}

impl Hierarchy {
    /// The dendrogram's merges, from `linkage`'s rows.
    pub fn merges(&self) -> Vec<crate::cluster::linkage::Merge> {
        self.linkage
            .iter()
            .map(|&(a, b, height, count)| crate::cluster::linkage::Merge { a, b, height, count })
            .collect()
    }
}

/// Reads and checks `hierarchy.json`.
pub fn read_hierarchy(path: &std::path::Path) -> Result<Hierarchy> {
    let bytes = std::fs::read(path).map_err(|e| crate::Error::io(path, "read", e))?;
    let h: Hierarchy = serde_json::from_slice(&bytes)
        .map_err(|e| crate::Error::invalid(path.display(), format!("not a windcap hierarchy.json: {e}")))?;
    if h.format != FORMAT {
        return Err(crate::Error::invalid(path.display(), format!("format is '{}', expected '{FORMAT}'", h.format)));
    }
    let n = h.features.len();
    let bad = |what: String| crate::Error::invalid(path.display(), what);
    if n < 2 || h.linkage.len() + 1 != n {
        return Err(bad(format!("{} linkage rows for {n} features", h.linkage.len())));
    }
    if let Some(c) = h.cuts.iter().find(|c| c.labels.len() != n) {
        return Err(bad(format!("the {}-group cut has {} labels for {n} features", c.groups, c.labels.len())));
    }
    if h.cuts.is_empty() {
        return Err(bad("no cuts".into()));
    }
    Ok(h)
}

/// Writes a condensed matrix as little-endian f64 in SciPy's `pdist` order (numpy reads it with
/// `fromfile(path, "<f8")`).
pub fn write_condensed(path: &std::path::Path, condensed: &[f64]) -> Result<()> {
    crate::output::write_atomic(path, |w| condensed.iter().try_for_each(|v| w.write_all(&v.to_le_bytes())))
}

/// The features the cluster stage groups: their ids and their image positions at every frame
/// (the complete tracks of `tracks.json`), and the image's size.
#[derive(Debug, Clone)]
pub struct Features {
    pub ids: Vec<usize>,
    pub width: usize,
    pub height: usize,
    pub paths: Paths,
}

/// Clusters `features`.
pub fn cluster_features(features: &Features, o: &ClusterOptions) -> Result<Hierarchy> {
    let n = features.ids.len();
    let mut d = compute_distances(&features.paths, o.distance.terms(), o.reject_sigmas)?;
    // The subspace distance counts its own groups (with the automatic cut) as it embeds.
    let mut counted = None;
    // Its groups came from Ward's linkage of its distances, which is the hierarchy's.
    let mut linked = None;
    if o.distance == Distance::Subspace {
        use crate::cluster::subspace::{count_and_embed, embedding_distances};
        let embedding = match o.cut {
            Cut::Groups(k) => embedding_distances(&features.paths, &d.condensed, k.min(n))?,
            Cut::Height(_) => embedding_distances(&features.paths, &d.condensed, 2)?,
            Cut::Auto { min, max } => {
                let (k, rise, embedding) = count_and_embed(&features.paths, &d.condensed, min, max.min(n - 1))?;
                counted = Some((k, rise));
                embedding
            }
        };
        d.condensed = embedding.distances;
        linked = (o.linkage == Linkage::Ward).then_some(embedding.merges);
    }
    if let Some(path) = &o.save_distances {
        write_condensed(path, &d.condensed)?;
    }
    let merges = match linked {
        Some(merges) => merges,
        None => compute_linkage(&mut d.condensed, n, o.linkage)?,
    };
    let height_between = |k: usize| {
        // The line between the last merge made with k groups left and the next one.
        let below = if k < n { merges[n - k - 1].height } else { 0.0 };
        let above = if k > 1 { merges[n - k].height } else { below };
        0.5 * (below + above)
    };
    let (groups, reason) = match o.cut {
        Cut::Groups(k) => (k, format!("{k} groups, as asked")),
        Cut::Height(h) => {
            let labels = cut_at_height(&merges, n, h)?;
            let k = labels.iter().max().map_or(0, |m| m + 1);
            (k, format!("cut at height {h}, as asked"))
        }
        Cut::Auto { .. } if let Some((k, rise)) = counted => {
            let split = crate::cluster::subspace::SPLIT_CUT;
            let why = if rise.is_nan() {
                format!("the most allowed; no split raised the normalised cut by more than {split}")
            } else {
                format!("one group more would raise the subspace affinity's normalised cut by {rise:.3} (over {split})")
            };
            (k, format!("{k} groups: {why}"))
        }
        Cut::Auto { min, max } => {
            // compute_distances has already refused fewer than 3 features.
            let (k, choice) = choose_group_count(&merges, &features.paths, min, max.min(n - 1))?;
            let share = crate::cluster::cut::SPLIT_SHARE * 100.0;
            let why = match choice {
                Choice::Motion(explained) => format!(
                    "further splits would each explain under {share:.0}% of the motion one rigid similarity leaves; \
                     a similarity per group explains {:.0}% of it",
                    100.0 * explained
                ),
                Choice::Exact => "the fewest groups that hold identical features only".to_string(),
                Choice::Rigid => "the features move as one rigid plant".to_string(),
            };
            (k, format!("{k} groups: {why}"))
        }
    };
    let terminal_labels = cut_into_groups(&merges, n, groups)?;
    let mut cuts = vec![CutLabels { groups, labels: terminal_labels.clone() }];
    let mut lod = o.lod.clone();
    lod.sort_unstable();
    lod.dedup();
    for k in lod.into_iter().filter(|&k| k != groups) {
        cuts.push(CutLabels { groups: k, labels: cut_into_groups(&merges, n, k)? });
    }
    let cut_height = match o.cut {
        Cut::Height(h) => h,
        _ => height_between(groups),
    };
    Ok(Hierarchy {
        format: FORMAT.into(),
        version: 1,
        width: features.width,
        height: features.height,
        frames: features.paths.x.len(),
        distance: o.distance,
        linkage_method: o.linkage,
        features: features.ids.clone(),
        inlier_frames: d.inlier_frames,
        rejected_frames: d.rejected_frames,
        frame_means: d.frame_means,
        linkage: merges.iter().map(|m| (m.a, m.b, m.height, m.count)).collect(),
        cuts,
        terminal_labels,
        cut_height,
        cut_reason: reason,
    })
}
