//! Colour kernels shared by stages that do not depend on each other: Rec. 709 luminance (the
//! footage's grey plane, the mask's segmentation) and the sRGB transfer curve (the render's
//! previews and its materials' colours).

/// The luminance of a linear RGB sample, by Rec. 709's weights.
pub fn luma(rgb: &[f32]) -> f32 {
    0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
}

/// A linear value as an 8-bit sRGB one, clamped to `[0, 1]` first.
pub fn to_srgb(v: f32) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.0031308 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn luma_weighs_by_rec_709() {
        assert_eq!(luma(&[1.0, 1.0, 1.0]), 0.2126 + 0.7152 + 0.0722);
        assert_eq!(luma(&[0.0, 1.0, 0.0]), 0.7152);
        assert_eq!(luma(&[0.0, 0.0, 0.0]), 0.0);
    }

    #[test]
    fn srgb_follows_the_curve_and_clamps() {
        assert_eq!(to_srgb(0.0), 0);
        assert_eq!(to_srgb(1.0), 255);
        assert_eq!(to_srgb(2.0), 255);
        assert_eq!(to_srgb(-1.0), 0);
        // The linear toe: 12.92 x 0.003 x 255 = 9.88.
        assert_eq!(to_srgb(0.003), 10);
        // Mid-grey 0.5 in sRGB is 0.7354 (188 of 255).
        assert_eq!(to_srgb(0.5), 188);
    }
}
