//! Stage 4, cluster: grouping tracked features into branches, and the hierarchy above them.
//!
//! This module holds the stage's machinery, in pipeline order: [`distance`] turns the complete
//! tracks into a composite dissimilarity of position (or rigidity) and velocity angle with
//! outlier frames rejected, [`linkage`] agglomerates it into a dendrogram (Ward's criterion or the paper's
//! average distance, through the `kodama` crate, in SciPy's conventions), and [`cut`] cuts that
//! dendrogram into terminal groups (a number of groups, a height, or chosen at the elbow of
//! the within-group dispersion) and nested levels of detail.

pub mod cut;
pub mod distance;
pub mod hierarchy;
pub mod linkage;
pub mod pictures;
