//! Single image files: PNG (8 and 16 bit), JPEG and OpenEXR, read into [`Frame`]s and written
//! back. EXR goes through the `exr` crate, the others through `image`.

use std::path::Path;

use crate::error::{Error, Result};
use crate::footage::{Frame, SampleDepth};
use crate::output::write_atomic;

/// The extensions of the image formats windcap reads, lower case.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "exr"];

fn extension(path: &Path) -> Option<String> {
    path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase())
}

/// Whether `path` names an image format windcap reads.
pub fn is_image(path: &Path) -> bool {
    extension(path).is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.as_str()))
}

fn is_exr(path: &Path) -> bool {
    extension(path).as_deref() == Some("exr")
}

/// Reads width, height and sample depth from the file's header, without decoding pixels.
pub fn read_header(path: &Path) -> Result<(usize, usize, SampleDepth)> {
    if !is_image(path) {
        return Err(unknown_extension(path));
    }
    if is_exr(path) {
        let meta = exr::meta::MetaData::read_from_file(path, false)
            .map_err(|e| Error::invalid(path.display(), format!("not a readable OpenEXR file: {e}")))?;
        let header = meta.headers.first().ok_or_else(|| Error::invalid(path.display(), "OpenEXR file has no layer"))?;
        return Ok((header.layer_size.width(), header.layer_size.height(), SampleDepth::F32));
    }
    let reader = open_reader(path)?;
    let decoder =
        reader.into_decoder().map_err(|e| Error::invalid(path.display(), format!("not a readable image: {e}")))?;
    let (w, h) = image::ImageDecoder::dimensions(&decoder);
    let depth = match image::ImageDecoder::color_type(&decoder).bytes_per_pixel()
        / image::ImageDecoder::color_type(&decoder).channel_count()
    {
        1 => SampleDepth::U8,
        2 => SampleDepth::U16,
        _ => SampleDepth::F32,
    };
    Ok((w as usize, h as usize, depth))
}

fn open_reader(path: &Path) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>> {
    image::ImageReader::open(path)
        .map_err(|e| Error::io(path, "open", e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, "read", e))
}

fn unknown_extension(path: &Path) -> Error {
    Error::not_supported(
        path.display(),
        format!("unknown image extension; windcap reads {}", IMAGE_EXTENSIONS.join(", ")),
    )
}

/// Decodes one image file into a frame (index 0, named after the file's stem).
pub fn read_image(path: &Path) -> Result<Frame> {
    if !is_image(path) {
        return Err(unknown_extension(path));
    }
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    if is_exr(path) {
        return crate::footage::openexr::read_exr(path, name);
    }
    check_jpeg_end(path)?;
    let img = open_reader(path)?
        .decode()
        .map_err(|e| Error::invalid(path.display(), format!("cannot decode image (corrupt or truncated?): {e}")))?;
    let (width, height) = (img.width() as usize, img.height() as usize);
    let (depth, rgb) = match img {
        image::DynamicImage::ImageLuma8(_)
        | image::DynamicImage::ImageLumaA8(_)
        | image::DynamicImage::ImageRgb8(_)
        | image::DynamicImage::ImageRgba8(_) => {
            (SampleDepth::U8, img.into_rgb8().into_raw().into_iter().map(|v| v as f32 / 255.0).collect())
        }
        image::DynamicImage::ImageLuma16(_)
        | image::DynamicImage::ImageLumaA16(_)
        | image::DynamicImage::ImageRgb16(_)
        | image::DynamicImage::ImageRgba16(_) => {
            (SampleDepth::U16, img.into_rgb16().into_raw().into_iter().map(|v| v as f32 / 65535.0).collect())
        }
        _ => (SampleDepth::F32, img.into_rgb32f().into_raw()),
    };
    Ok(Frame { index: 0, name, width, height, depth, rgb })
}

/// Refuses a JPEG file that does not end in its end-of-image marker (`FF D9`, padding after it
/// allowed): JPEG decoders fill the missing rows of a file cut short, and a frame read that way
/// would silently lose the plant.
fn check_jpeg_end(path: &Path) -> Result<()> {
    let is_jpeg = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("jpg") || e.eq_ignore_ascii_case("jpeg"));
    if !is_jpeg {
        return Ok(());
    }
    use std::io::{Read, Seek, SeekFrom};
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, "read", e))?;
    let len = file.seek(SeekFrom::End(0)).map_err(|e| Error::io(path, "read", e))?;
    let tail_len = len.min(4096);
    let mut tail = vec![0u8; tail_len as usize];
    file.seek(SeekFrom::Start(len - tail_len))
        .and_then(|_| file.read_exact(&mut tail))
        .map_err(|e| Error::io(path, "read", e))?;
    let end = tail.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    if end < 2 || tail[end - 2..end] != [0xFF, 0xD9] {
        return Err(Error::invalid(path.display(), "truncated JPEG: the file does not end in its end-of-image marker"));
    }
    Ok(())
}

/// Writes RGB samples as an 8-bit or 16-bit PNG (values clamped to `[0, 1]`), atomically.
pub fn write_png(path: &Path, width: usize, height: usize, rgb: &[f32], depth: SampleDepth) -> Result<()> {
    let (w, h) = (width as u32, height as u32);
    let encoded: image::DynamicImage = match depth {
        SampleDepth::U8 => {
            image::RgbImage::from_raw(w, h, rgb.iter().map(|&v| quantize(v, 255.0) as u8).collect()).map(Into::into)
        }
        _ => image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(
            w,
            h,
            rgb.iter().map(|&v| quantize(v, 65535.0) as u16).collect(),
        )
        .map(Into::into),
    }
    .ok_or_else(|| Error::invalid(path.display(), "sample count does not match the image size"))?;
    write_image(path, &encoded)
}

/// Writes a one-channel 8-bit PNG, atomically.
pub fn write_gray_png(path: &Path, width: usize, height: usize, gray: Vec<u8>) -> Result<()> {
    let img = image::GrayImage::from_raw(width as u32, height as u32, gray)
        .ok_or_else(|| Error::invalid(path.display(), "sample count does not match the image size"))?;
    write_image(path, &img.into())
}

/// Encodes `img` as PNG and writes it, atomically.
pub fn write_image(path: &Path, img: &image::DynamicImage) -> Result<()> {
    write_atomic(path, |w| {
        let mut buf = std::io::Cursor::new(Vec::new());
        img.write_to(&mut buf, image::ImageFormat::Png).map_err(std::io::Error::other)?;
        w.write_all(buf.get_ref())
    })
}

fn quantize(v: f32, max: f32) -> f32 {
    (v.clamp(0.0, 1.0) * max).round()
}
