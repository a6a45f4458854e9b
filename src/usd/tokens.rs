//! USD's words as windcap writes them, and identifiers made valid.

pub const SKEL_ROOT: &str = "SkelRoot";
pub const SKELETON: &str = "Skeleton";
pub const SKEL_ANIMATION: &str = "SkelAnimation";
pub const POINTS: &str = "Points";
pub const XFORM: &str = "Xform";
pub const SKEL_BINDING_API: &str = "SkelBindingAPI";
pub const LOD_VARIANT_SET: &str = "lod";
/// The prim names under the root.
pub const SKELETON_PRIM: &str = "Skeleton";
pub const ANIMATION_PRIM: &str = "Animation";
pub const REPLICA_PRIM: &str = "Replica";
/// The bound plant's meshes, under the root prim.
pub const GEOM_PRIM: &str = "Geom";
/// The bound plant's `customData` key naming its skeleton asset.
pub const SKELETON_CUSTOM_DATA: &str = "windcapSkeleton";

/// `name` as a USD identifier (`[A-Za-z_][A-Za-z0-9_]*`): every other character becomes `_`,
/// and a leading digit, or an empty name, gets a `_` in front.
pub fn make_identifier(name: &str) -> String {
    let mut out: String = name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if out.chars().next().is_none_or(|c| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// Whether `name` is a USD identifier.
pub fn is_identifier(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_made_valid() {
        assert_eq!(make_identifier("Plant"), "Plant");
        assert_eq!(make_identifier("my shrub-2"), "my_shrub_2");
        assert_eq!(make_identifier("4leaf"), "_4leaf");
        assert_eq!(make_identifier("érable"), "_rable");
        assert_eq!(make_identifier(""), "_");
        for name in ["Plant", "my shrub-2", "4leaf", "érable", "", "日本"] {
            assert!(is_identifier(&make_identifier(name)), "{name}");
        }
        assert!(!is_identifier("a b") && !is_identifier("1a") && !is_identifier(""));
    }
}
