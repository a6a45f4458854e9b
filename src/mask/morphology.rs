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
    filter(mask, width, height, radius, u8::min)
}

fn dilate(mask: &[u8], width: usize, height: usize, radius: usize) -> Vec<u8> {
    filter(mask, width, height, radius, u8::max)
}

/// The square filter of `op` (min or max): along rows, then along columns.
fn filter(mask: &[u8], width: usize, height: usize, radius: usize, op: fn(u8, u8) -> u8) -> Vec<u8> {
    let mut rows = vec![0u8; mask.len()];
    for (src, dst) in mask.chunks_exact(width).zip(rows.chunks_exact_mut(width)) {
        for (x, d) in dst.iter_mut().enumerate() {
            let window = &src[x.saturating_sub(radius)..(x + radius + 1).min(width)];
            *d = window.iter().copied().reduce(op).expect("a window holds its centre");
        }
    }
    let mut out = vec![0u8; mask.len()];
    for y in 0..height {
        let (lo, hi) = (y.saturating_sub(radius), (y + radius + 1).min(height));
        let dst = &mut out[y * width..(y + 1) * width];
        dst.copy_from_slice(&rows[lo * width..(lo + 1) * width]);
        for yy in lo + 1..hi {
            for (d, &s) in dst.iter_mut().zip(&rows[yy * width..(yy + 1) * width]) {
                *d = op(*d, s);
            }
        }
    }
    out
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
