//! USD's words as windcap writes and reads them (schema types, attribute and relationship
//! names, metadata keys), and identifiers made valid.

// Prim types and applied schemas.
pub const SKEL_ROOT: &str = "SkelRoot";
pub const SKELETON: &str = "Skeleton";
pub const SKEL_ANIMATION: &str = "SkelAnimation";
pub const POINTS: &str = "Points";
pub const MESH: &str = "Mesh";
pub const XFORM: &str = "Xform";
pub const SCOPE: &str = "Scope";
pub const MATERIAL: &str = "Material";
pub const SHADER: &str = "Shader";
pub const SKEL_BINDING_API: &str = "SkelBindingAPI";
pub const MATERIAL_BINDING_API: &str = "MaterialBindingAPI";
pub const LOD_VARIANT_SET: &str = "lod";

// Layer metadata.
pub const END_TIME_CODE: &str = "endTimeCode";
pub const FRAMES_PER_SECOND: &str = "framesPerSecond";
pub const METERS_PER_UNIT: &str = "metersPerUnit";
pub const START_TIME_CODE: &str = "startTimeCode";
pub const TIME_CODES_PER_SECOND: &str = "timeCodesPerSecond";
pub const UP_AXIS: &str = "upAxis";

// Prim and attribute metadata.
pub const KIND: &str = "kind";
pub const ELEMENT_SIZE: &str = "elementSize";
pub const INTERPOLATION: &str = "interpolation";
pub const API_SCHEMAS: &str = "apiSchemas";

// UsdSkel's attributes and relationships.
pub const JOINTS: &str = "joints";
pub const BIND_TRANSFORMS: &str = "bindTransforms";
pub const REST_TRANSFORMS: &str = "restTransforms";
pub const ANIMATION_SOURCE: &str = "skel:animationSource";
pub const SKELETON_REL: &str = "skel:skeleton";
pub const ROTATIONS: &str = "rotations";
pub const SCALES: &str = "scales";
pub const TRANSLATIONS: &str = "translations";
pub const JOINT_INDICES: &str = "primvars:skel:jointIndices";
pub const JOINT_WEIGHTS: &str = "primvars:skel:jointWeights";
pub const GEOM_BIND_TRANSFORM: &str = "primvars:skel:geomBindTransform";

// UsdGeom's attributes.
pub const POINTS_ATTR: &str = "points";
pub const EXTENT: &str = "extent";
pub const EXTENTS_HINT: &str = "extentsHint";
pub const GEOM_MODEL_API: &str = "GeomModelAPI";
pub const DOUBLE_SIDED: &str = "doubleSided";
pub const WIDTHS: &str = "widths";
pub const DISPLAY_COLOR: &str = "primvars:displayColor";
pub const FACE_VERTEX_COUNTS: &str = "faceVertexCounts";
pub const FACE_VERTEX_INDICES: &str = "faceVertexIndices";
pub const NORMALS: &str = "normals";
pub const ST: &str = "primvars:st";
pub const POINT_INSTANCER: &str = "PointInstancer";
pub const PROTOTYPES: &str = "prototypes";
pub const SUBDIVISION_SCHEME: &str = "subdivisionScheme";
pub const XFORM_OP_TRANSFORM: &str = "xformOp:transform";
pub const XFORM_OP_TRANSLATE: &str = "xformOp:translate";
pub const XFORM_OP_ROTATE_Y: &str = "xformOp:rotateY";
pub const XFORM_OP_SCALE: &str = "xformOp:scale";
pub const XFORM_OP_ORDER: &str = "xformOpOrder";

// UsdShade's.
pub const MATERIAL_BINDING: &str = "material:binding";
pub const INFO_ID: &str = "info:id";
pub const DIFFUSE_COLOR: &str = "inputs:diffuseColor";
pub const INPUTS_FILE: &str = "inputs:file";
pub const PREVIEW_SURFACE: &str = "UsdPreviewSurface";
pub const UV_TEXTURE: &str = "UsdUVTexture";
pub const PRIMVAR_READER_FLOAT2: &str = "UsdPrimvarReader_float2";
pub const OUTPUTS_SURFACE: &str = "outputs:surface";
pub const OUTPUTS_RGB: &str = "outputs:rgb";
pub const OUTPUTS_A: &str = "outputs:a";
pub const OUTPUTS_R: &str = "outputs:r";
pub const OPACITY: &str = "inputs:opacity";
pub const OPACITY_THRESHOLD: &str = "inputs:opacityThreshold";
pub const NORMAL_INPUT: &str = "inputs:normal";
pub const INPUTS_SCALE: &str = "inputs:scale";
pub const INPUTS_BIAS: &str = "inputs:bias";
pub const INPUTS_SOURCE_COLOR_SPACE: &str = "inputs:sourceColorSpace";
pub const OUTPUTS_RESULT: &str = "outputs:result";
pub const ROUGHNESS: &str = "inputs:roughness";
pub const INPUTS_ST: &str = "inputs:st";
pub const INPUTS_VARNAME: &str = "inputs:varname";
/// The prim names under the root.
pub const SKELETON_PRIM: &str = "Skeleton";
pub const ANIMATION_PRIM: &str = "Animation";
pub const REPLICA_PRIM: &str = "Replica";
/// The bound plant's meshes, under the root prim.
pub const GEOM_PRIM: &str = "Geom";
/// The bound plant's materials, under the root prim.
pub const LOOKS_PRIM: &str = "Looks";
/// The bound plant's `customData` key naming its skeleton asset.
pub const SKELETON_CUSTOM_DATA: &str = "windcapSkeleton";
/// The bound plant's `customData` entry holding how its skeleton asset was placed on the mesh.
pub const PLACEMENT_CUSTOM_DATA: &str = "windcapPlacement";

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
