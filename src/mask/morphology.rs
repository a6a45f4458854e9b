//! Morphological clean-up of a plant mask: an opening removes isolated background pixels
//! mistaken for plant (at 95% confidence, one background pixel in twenty is), a closing fills
//! pin-holes in leaves. Both use a square of side `2r + 1`, through imageproc.

use image::GrayImage;
use imageproc::distance_transform::Norm;
use imageproc::morphology::{close, open};

/// `mask` opened, then closed, by a square of radius `radius` pixels.
pub fn clean_mask(mask: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    let img = GrayImage::from_raw(width as u32, height as u32, mask.to_vec()).expect("mask size matches");
    let k = radius.min(255) as u8;
    close(&open(&img, Norm::LInf, k), Norm::LInf, k).into_raw()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opening_removes_specks_and_keeps_blobs() {
        let (w, h) = (12, 10);
        let mut mask = vec![0u8; w * h];
        mask[w + 1] = 255;
        for y in 3..7 {
            for x in 5..10 {
                mask[y * w + x] = 255;
            }
        }
        let cleaned = clean_mask(&mask, w, h, 1);
        assert_eq!(cleaned[w + 1], 0);
        assert_eq!(cleaned.iter().filter(|&&m| m == 255).count(), 20);
    }
}
