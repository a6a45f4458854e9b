//! Numeric kernels shared by stages that do not otherwise depend on each other (the tracker's
//! Lucas-Kanade sums, the cluster stage's distances; the quantiles of the still test and the
//! capture report; the medians of the background model and the subspace affinity).

/// The dot product of two equal-length slices, summed in eight independent lanes so the
/// compiler can keep them in vector registers (a single running sum is a dependency chain it
/// may not reorder).
#[inline(always)]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// The upper median of `values` (the middle one, or the larger of the two middle ones) under
/// `order` (`f32::total_cmp`, `f64::total_cmp`), by selection, which reorders `values`; `None`
/// for none.
pub fn median<T: Copy>(values: &mut [T], order: fn(&T, &T) -> std::cmp::Ordering) -> Option<T> {
    if values.is_empty() {
        return None;
    }
    let half = values.len() / 2;
    Some(*values.select_nth_unstable_by(half, order).1)
}

/// The `q` quantile of `values` (sorted in place), the nearest rank; 0 for none.
pub fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}

/// `(dot(d, a), dot(d, b))` in one pass, in eight independent lanes each.
#[inline]
pub fn dot2(d: &[f32], a: &[f32], b: &[f32]) -> (f32, f32) {
    let (mut la, mut lb) = ([0f32; 8], [0f32; 8]);
    let (cd, ca, cb) = (d.chunks_exact(8), a.chunks_exact(8), b.chunks_exact(8));
    let (mut ta, mut tb) = (0f32, 0f32);
    for ((x, y), z) in cd.remainder().iter().zip(ca.remainder()).zip(cb.remainder()) {
        ta += x * y;
        tb += x * z;
    }
    for ((x, y), z) in cd.zip(ca).zip(cb) {
        for k in 0..8 {
            la[k] += x[k] * y[k];
            lb[k] += x[k] * z[k];
        }
    }
    (la.iter().sum::<f32>() + ta, lb.iter().sum::<f32>() + tb)
}

/// A zeroed matrix of `len` entries whose pages the kernel is asked to back with huge pages
/// (Linux's transparent huge pages, where they are on `madvise`): an O(n^2) dissimilarity
/// matrix is walked down its columns, an entry a row apart, and with 4 KiB pages nearly every
/// step of such a walk misses the address-translation cache. The pages are not touched yet, so
/// they are faulted in large from the first write.
pub fn zeroed_matrix(len: usize) -> Vec<f64> {
    let mut v = vec![0f64; len];
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = v.as_mut_ptr() as usize;
        let (first, last) = (start.next_multiple_of(HUGE), (start + len * 8) & !(HUGE - 1));
        if last > first {
            // SAFETY: the range lies inside `v`'s allocation; the advice changes no contents.
            unsafe { libc::madvise(first as *mut libc::c_void, last - first, libc::MADV_HUGEPAGE) };
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_upper_middle_value() {
        assert_eq!(median(&mut [3.0f32, 1.0, 2.0], f32::total_cmp), Some(2.0));
        assert_eq!(median(&mut [4.0f32, 1.0, 3.0, 2.0], f32::total_cmp), Some(3.0));
        assert_eq!(median(&mut [0.5f64, -1.0, f64::INFINITY, 7.0, 2.0], f64::total_cmp), Some(2.0));
        assert_eq!(median(&mut [], f64::total_cmp), None);
        // The same value as the quantile's nearest rank at one half, without the sort.
        let mut v: Vec<f64> = (0..101).map(|i| ((i * 37) % 101) as f64).collect();
        assert_eq!(median(&mut v.clone(), f64::total_cmp), Some(percentile(&mut v, 0.5)));
    }
}
