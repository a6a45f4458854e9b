//! Stage 4, cluster: grouping tracked features into branches, and the hierarchy above them.
//!
//! In: the features' image paths ([`hierarchy::Features`], the complete tracks). Out:
//! `hierarchy.json` ([`hierarchy::Hierarchy`]: the dendrogram, its cuts and levels of detail)
//! and pictures of them. Start with [`hierarchy::cluster_features`]. In pipeline order:
//! [`distance`] turns the paths into a composite dissimilarity of position (or rigidity) and
//! velocity angle with outlier frames rejected, [`linkage`] agglomerates it into a dendrogram
//! (Ward's criterion or the paper's average distance, by the nearest-neighbour chain, in SciPy's
//! conventions), and [`cut`] cuts that dendrogram into terminal groups (a number of groups, a
//! height, or chosen by the motion each split explains) and nested levels of detail;
//! [`pictures`] draws the dendrogram (SVG) and the groups over the first frame; [`subspace`]
//! is the distance that sees rigid parts turning in depth.

pub mod cut;
pub mod distance;
pub mod hierarchy;
pub mod linkage;
mod passes;
pub mod pictures;
pub mod subspace;
