//! Morphological clean-up of a plant mask: an opening removes isolated background pixels
//! mistaken for plant (at 95% confidence, one background pixel in twenty is), a closing fills
//! pin-holes in leaves. Both use a square of side `2r + 1`, as separable running minima and
//! maxima (a square is the product of two segments), so the cost does not grow with the
//! picture's content. Pixels outside the picture are left out of each window.

/// `mask` opened, then closed, by a square of radius `radius` pixels.
pub fn clean_mask(mask: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    let opened = dilate(&erode(mask, width, height, radius), width, height, radius);
    erode(&dilate(&opened, width, height, radius), width, height, radius)
}

fn erode(mask: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    filter(mask, width, height, radius, |a: u8, b: u8| a.min(b))
}

/// `mask` dilated by a square of radius `radius`: each pixel the largest within that square.
pub fn dilate(mask: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    filter(mask, width, height, radius, |a: u8, b: u8| a.max(b))
}

/// The square filter of `op` (min or max): along rows, then along columns, each pass folding
/// the picture with copies of itself shifted by 1 to `radius` pixels (slice-wide operations
/// the compiler vectorises).
fn filter(mask: &[u8], width: usize, height: usize, radius: usize, op: impl Fn(u8, u8) -> u8 + Copy) -> Vec<u8> {
    let mut rows = mask.to_vec();
    for (src, dst) in mask.chunks_exact(width).zip(rows.chunks_exact_mut(width)) {
        for k in 1..=radius.min(width - 1) {
            combine(&mut dst[k..], &src[..width - k], op);
            combine(&mut dst[..width - k], &src[k..], op);
        }
    }
    let mut out = rows.clone();
    for k in 1..=radius.min(height - 1) {
        let shift = k * width;
        combine(&mut out[shift..], &rows[..rows.len() - shift], op);
        combine(&mut out[..rows.len() - shift], &rows[shift..], op);
    }
    out
}

fn combine(dst: &mut [u8], src: &[u8], op: impl Fn(u8, u8) -> u8) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = op(*d, s);
    }
}

/// The 8-connected pieces of `mask`'s plant pixels (`width` x `height`): per pixel its piece's
/// label (0 off the plant), and per label its size in pixels (`sizes[0]` counts the rest).
pub fn pieces(mask: &[u8], width: usize, height: usize) -> (Vec<u32>, Vec<usize>) {
    let Some(image) = image::GrayImage::from_raw(width as u32, height as u32, mask[..width * height].to_vec()) else {
        return (vec![0; width * height], vec![width * height]);
    };
    let labels: Vec<u32> = imageproc::region_labelling::connected_components(
        &image,
        imageproc::region_labelling::Connectivity::Eight,
        image::Luma([0u8]),
    )
    .into_raw();
    let mut sizes = vec![0usize; labels.iter().copied().max().unwrap_or(0) as usize + 1];
    for &l in &labels {
        sizes[l as usize] += 1;
    }
    (labels, sizes)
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

    #[test]
    fn closing_fills_a_pin_hole() {
        let (w, h) = (11, 11);
        let mut mask = vec![0u8; w * h];
        for y in 2..9 {
            for x in 2..9 {
                mask[y * w + x] = 255;
            }
        }
        mask[5 * w + 5] = 0;
        let cleaned = clean_mask(&mask, w, h, 1);
        assert_eq!(cleaned[5 * w + 5], 255);
        assert_eq!(cleaned.iter().filter(|&&m| m == 255).count(), 49);
    }
}
