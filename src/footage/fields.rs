//! Deinterlacing: each interlaced frame becomes two fields, each brought back to full height by
//! interpolating the missing lines, so each field keeps its true vertical position (a plain
//! line double would make the picture bob by half a line from field to field).

use crate::error::Result;
use crate::footage::Frame;

/// Which field of an interlaced frame was exposed first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldOrder {
    /// The even lines (0, 2, ...) first.
    Top,
    /// The odd lines (1, 3, ...) first.
    Bottom,
}

/// The field of `frame` made of the lines of `parity` (0 even, 1 odd), at full height.
pub fn extract_field(frame: &Frame, parity: usize) -> Vec<f32> {
    let (w, h) = (frame.width, frame.height);
    let row = |y: usize| &frame.rgb[3 * w * y..3 * w * (y + 1)];
    let mut out = vec![0f32; frame.rgb.len()];
    for y in 0..h {
        let dst = &mut out[3 * w * y..3 * w * (y + 1)];
        if y % 2 == parity {
            dst.copy_from_slice(row(y));
            continue;
        }
        // The field's lines nearest above and below, clamped at the picture's edges.
        let above = if y >= 1 { Some(y - 1) } else { None };
        let below = if y + 1 < h { Some(y + 1) } else { None };
        match (above, below) {
            (Some(a), Some(b)) => {
                for ((d, &p), &q) in dst.iter_mut().zip(row(a)).zip(row(b)) {
                    *d = 0.5 * (p + q);
                }
            }
            (Some(a), None) => dst.copy_from_slice(row(a)),
            (None, Some(b)) => dst.copy_from_slice(row(b)),
            (None, None) => dst.copy_from_slice(row(y)),
        }
    }
    out
}

/// Splits a stream of frames into a stream of fields, twice as many.
pub struct Fields<I> {
    frames: I,
    order: FieldOrder,
    pending: Option<Frame>,
}

impl<I> Fields<I> {
    pub fn new(frames: I, order: FieldOrder) -> Self {
        Self { frames, order, pending: None }
    }
}

impl<I: Iterator<Item = Result<Frame>>> Iterator for Fields<I> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Result<Frame>> {
        if let Some(second) = self.pending.take() {
            return Some(Ok(second));
        }
        let frame = match self.frames.next()? {
            Ok(f) => f,
            Err(e) => return Some(Err(e)),
        };
        let (first_parity, second_parity) = match self.order {
            FieldOrder::Top => (0, 1),
            FieldOrder::Bottom => (1, 0),
        };
        let field = |parity: usize, slot: usize| Frame {
            index: 2 * frame.index + slot,
            name: format!("{}_f{slot}", frame.name),
            rgb: extract_field(&frame, parity),
            ..frame.clone()
        };
        self.pending = Some(field(second_parity, 1));
        Some(Ok(field(first_parity, 0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footage::SampleDepth;

    fn frame_of_rows(rows: &[f32]) -> Frame {
        Frame {
            index: 0,
            name: "f".into(),
            width: 1,
            height: rows.len(),
            depth: SampleDepth::U8,
            rgb: rows.iter().flat_map(|&v| [v, v, v]).collect(),
        }
    }

    #[test]
    fn fields_keep_their_lines_and_interpolate_the_others() {
        let f = frame_of_rows(&[0.0, 1.0, 0.2, 0.9]);
        let top: Vec<f32> = extract_field(&f, 0).chunks(3).map(|p| p[0]).collect();
        let bottom: Vec<f32> = extract_field(&f, 1).chunks(3).map(|p| p[0]).collect();
        assert_eq!(top, vec![0.0, 0.1, 0.2, 0.2]);
        assert_eq!(bottom, vec![1.0, 1.0, 0.95, 0.9]);
    }

    #[test]
    fn each_frame_gives_two_fields_in_order() {
        let second = Frame { index: 1, ..frame_of_rows(&[0.5, 0.7]) };
        let frames = vec![Ok(frame_of_rows(&[0.0, 1.0])), Ok(second)];
        let fields: Vec<Frame> = Fields::new(frames.into_iter(), FieldOrder::Bottom).map(|f| f.unwrap()).collect();
        assert_eq!(fields.len(), 4);
        assert_eq!(fields.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(), ["f_f0", "f_f1", "f_f0", "f_f1"]);
        assert_eq!(fields[0].rgb[0], 1.0);
        assert_eq!(fields[1].rgb[0], 0.0);
        assert_eq!(fields.iter().map(|f| f.index).collect::<Vec<_>>(), [0, 1, 2, 3]);
    }
}
