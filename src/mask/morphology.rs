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

/// The 8-connected pieces of `mask`'s plant pixels (`width` x `height`; neighbours of one
/// value, as imageproc's `connected_components` has them): per pixel its piece's label (0 off
/// the plant; numbered in the order the pieces first appear, row by row), and per label its
/// size in pixels (`sizes[0]` counts the rest). Each row's runs of one value are joined to the
/// runs they touch in the row above, so the work grows with the runs, not the pixels.
pub fn pieces(mask: &[u8], width: usize, height: usize) -> (Vec<u32>, Vec<usize>) {
    let (runs, rows) = row_runs(&mask[..width * height], width);
    let mut sets = crate::unionfind::UnionFind::new(runs.len());
    for y in 1..height {
        let (above, here) = (rows[y - 1]..rows[y], rows[y]..rows[y + 1]);
        let mut first = above.start;
        for i in here {
            let r = runs[i];
            // Runs above that end before this one's left neighbour touch none after it either.
            while first < above.end && runs[first].end < r.start {
                first += 1;
            }
            for (a, up) in runs[first..above.end].iter().enumerate() {
                if up.start > r.end {
                    break;
                }
                if up.value == r.value {
                    sets.union(first + a, i);
                }
            }
        }
    }
    let mut labels = vec![0u32; width * height];
    let mut sizes = vec![0usize];
    let mut label_of = vec![0u32; runs.len()];
    for (i, r) in runs.iter().enumerate() {
        let root = sets.find(i);
        if label_of[root] == 0 {
            label_of[root] = sizes.len() as u32;
            sizes.push(0);
        }
        let label = label_of[root];
        labels[r.row * width + r.start..r.row * width + r.end].fill(label);
        sizes[label as usize] += r.end - r.start;
    }
    sizes[0] = width * height - sizes[1..].iter().sum::<usize>();
    (labels, sizes)
}

/// A run of one non-zero value along a row, `start..end`.
#[derive(Debug, Clone, Copy)]
struct Run {
    row: usize,
    start: usize,
    end: usize,
    value: u8,
}

/// The runs of `mask` (`width` wide) in raster order, and where each row's begin (one more
/// entry than rows, the last the count).
fn row_runs(mask: &[u8], width: usize) -> (Vec<Run>, Vec<usize>) {
    let mut runs = Vec::new();
    let mut rows = vec![0];
    for (row, line) in mask.chunks_exact(width.max(1)).enumerate() {
        let mut x = 0;
        while x < line.len() {
            let value = line[x];
            let start = x;
            while x < line.len() && line[x] == value {
                x += 1;
            }
            if value != 0 {
                runs.push(Run { row, start, end: x, value });
            }
        }
        rows.push(runs.len());
    }
    (runs, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// imageproc's labelling, the oracle.
    fn imageproc_pieces(mask: &[u8], width: usize, height: usize) -> Vec<u32> {
        let image = image::GrayImage::from_raw(width as u32, height as u32, mask.to_vec()).unwrap();
        let eight = imageproc::region_labelling::Connectivity::Eight;
        imageproc::region_labelling::connected_components(&image, eight, image::Luma([0u8])).into_raw()
    }

    #[test]
    fn pieces_are_imageprocs_on_random_masks() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..300 {
            let (w, h) = (rng.random_range(1..40), rng.random_range(1..30));
            let density = rng.random_range(0.05..0.8);
            // Some masks of two plant values, whose pieces do not join.
            let values: &[u8] = if case % 3 == 0 { &[255, 128] } else { &[255] };
            let mask: Vec<u8> = (0..w * h)
                .map(|_| if rng.random_bool(density) { values[rng.random_range(0..values.len())] } else { 0 })
                .collect();
            let (labels, sizes) = pieces(&mask, w, h);
            assert_eq!(labels, imageproc_pieces(&mask, w, h), "case {case}: {w}x{h}");
            for (l, &n) in sizes.iter().enumerate() {
                assert_eq!(labels.iter().filter(|&&k| k as usize == l).count(), n, "case {case}");
            }
        }
    }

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
