//! OpenEXR in and out, through the `exr` crate: every EXR windcap reads (footage, a renderer's
//! output) or writes (masked footage, synthetic plates, rendered frames). Reads refuse a header
//! claiming more pixels than windcap reads before allocating for it; writes are atomic and
//! deterministic (the tiles in increasing order, no time stamp), so the same pixels give the
//! same bytes.

use std::path::Path;

use crate::error::{Error, Result};
use crate::footage::{Frame, SampleDepth};
use crate::output::write_atomic;

/// The most pixels windcap reads from one image: 16384 x 16384.
pub const MAX_PIXELS: usize = 1 << 28;

/// Refuses an OpenEXR file whose header claims more than `MAX_PIXELS` in a layer, before any
/// pixel buffer is made for it (the header's word alone must not decide an allocation).
pub fn check_exr_size(path: &Path) -> Result<()> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| Error::invalid(path.display(), format!("not a readable OpenEXR file: {e}")))?;
    for header in &meta.headers {
        let size = header.layer_size;
        if size.width().checked_mul(size.height()).is_none_or(|n| n > MAX_PIXELS) {
            return Err(Error::invalid(
                path.display(),
                format!(
                    "its header claims {}x{} pixels, more than windcap reads (16384 x 16384): corrupt?",
                    size.width(),
                    size.height()
                ),
            ));
        }
    }
    Ok(())
}

pub(crate) fn read_exr(path: &Path, name: String) -> Result<Frame> {
    use exr::prelude::*;
    check_exr_size(path)?;
    let image = read_first_rgba_layer_from_file(
        path,
        |resolution, _| (resolution.width(), vec![0f32; resolution.width() * resolution.height() * 3]),
        |(width, rgb), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = 3 * (pos.y() * *width + pos.x());
            rgb[i] = r;
            rgb[i + 1] = g;
            rgb[i + 2] = b;
        },
    )
    .map_err(|e| {
        crate::error::Error::invalid(
            path.display(),
            format!("cannot read OpenEXR RGB layer (corrupt, truncated, or no R, G, B channels?): {e}"),
        )
    })?;
    let size = image.layer_data.size;
    let (_, rgb) = image.layer_data.channel_data.pixels;
    Ok(Frame { index: 0, name, width: size.width(), height: size.height(), depth: SampleDepth::F32, rgb })
}

/// Reads an RGBA EXR as linear floats, row-major, top row first.
pub fn read_rgba_exr(path: &Path) -> Result<(usize, usize, Vec<[f32; 4]>)> {
    check_exr_size(path)?;
    let image = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |resolution, _| {
            (resolution.width(), resolution.height(), vec![[0f32; 4]; resolution.width() * resolution.height()])
        },
        |(w, _, px): &mut (usize, usize, Vec<[f32; 4]>),
         pos: exr::math::Vec2<usize>,
         (r, g, b, a): (f32, f32, f32, f32)| { px[pos.y() * *w + pos.x()] = [r, g, b, a] },
    )
    .map_err(|e| Error::invalid(path.display(), format!("not a readable EXR: {e}")))?;
    let (w, h, px) = image.layer_data.channel_data.pixels;
    Ok((w, h, px))
}

/// Writes RGBA samples (row-major, top row first) as a 32-bit float OpenEXR file with
/// straight attributes (no time stamp: the same pixels give the same bytes), atomically.
pub fn write_rgba_exr(path: &Path, width: usize, height: usize, rgba: &[[f32; 4]]) -> Result<()> {
    use exr::prelude::*;
    let channels = SpecificChannels::rgba(|pos: Vec2<usize>| {
        let [r, g, b, a] = rgba[pos.y() * width + pos.x()];
        (r, g, b, a)
    });
    let image = Image::from_encoded_channels((width, height), deterministic(), channels);
    write_atomic(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        image.write().to_buffered(&mut buf).map_err(std::io::Error::other)?;
        w.write_all(buf.get_ref())
    })
}

/// The EXR encoding windcap writes: lossless RLE in tiles, the tiles in increasing order, so that
/// the file's bytes do not depend on which of the compressing threads finished first.
fn deterministic() -> exr::prelude::Encoding {
    exr::prelude::Encoding { line_order: exr::prelude::LineOrder::Increasing, ..exr::prelude::Encoding::FAST_LOSSLESS }
}

/// Writes RGB samples as a 32-bit float OpenEXR file, atomically.
pub fn write_exr(path: &Path, width: usize, height: usize, rgb: &[f32]) -> Result<()> {
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
        let i = 3 * (pos.y() * width + pos.x());
        (rgb[i], rgb[i + 1], rgb[i + 2])
    });
    let image = Image::from_encoded_channels((width, height), deterministic(), channels);
    write_atomic(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        image.write().to_buffered(&mut buf).map_err(std::io::Error::other)?;
        w.write_all(buf.get_ref())
    })
}
