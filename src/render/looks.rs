//! The images both renderers draw a mesh with, prepared once per batch from its material into
//! `OUT/textures/`: the colour texture without its alpha (sRGB), the opacity as a grey image
//! (thresholded to 0 and 1 at the material's cutoff for a cut-out, graded for a blend), and for
//! POV-Ray, which reads transparency from a PNG's alpha, the two as one RGBA image. Both
//! renderers look the images up by nearest texel, so a cut-out's edge falls where the
//! thresholded image says in both; the images are at least 512 texels across (a smaller
//! source is resampled first), so that the threshold follows the interpolated opacity, as a
//! real-time client's alpha test does.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::mesh::{AlphaMode, Material, OpacityTexture};
use crate::render::scene::Look;

/// The smallest side a prepared opacity image has, texels.
const OPACITY_SIDE: u32 = 512;

/// The looks of `materials` (in order; `has_uvs` says whether each mesh can carry a texture),
/// their images written into `dir`.
pub fn prepare_looks(materials: &[(&Material, bool)], dir: &Path) -> Result<Vec<Look>> {
    let mut done: Vec<((&Material, bool), Look)> = Vec::new();
    let mut out = Vec::with_capacity(materials.len());
    for &(material, has_uvs) in materials {
        if let Some((_, look)) = done.iter().find(|(k, _)| *k == (material, has_uvs)) {
            out.push(look.clone());
            continue;
        }
        let look = prepare(material, has_uvs, dir, done.len())?;
        done.push(((material, has_uvs), look.clone()));
        out.push(look);
    }
    Ok(out)
}

fn prepare(m: &Material, has_uvs: bool, dir: &Path, k: usize) -> Result<Look> {
    let mut look = Look {
        colour: m.base_color,
        texture: None,
        opacity: None,
        rgba: None,
        constant_opacity: 1.0,
        double_sided: m.double_sided,
    };
    let colour = match (&m.base_color_texture, has_uvs) {
        (Some(image), true) => Some(image.decode()?),
        _ => None,
    };
    // The opacity as a grey image where a texture gives it, thresholded for a cut-out.
    let mut opacity: Option<image::GrayImage> = None;
    if m.alpha_mode != AlphaMode::Opaque {
        let grey = match (&m.opacity_texture, has_uvs) {
            (Some(OpacityTexture::BaseColorAlpha), true) => {
                colour.as_ref().filter(|c| c.color().has_alpha()).map(crate::mesh::images::opacity_channel)
            }
            (Some(OpacityTexture::Own(image)), true) => Some(crate::mesh::images::opacity_channel(&image.decode()?)),
            _ => None,
        };
        match grey {
            Some(grey) => {
                let grey = at_least(grey, OPACITY_SIDE);
                let grey = match m.alpha_mode {
                    AlphaMode::Mask { cutoff } => {
                        let level = cutoff.clamp(0.0, 1.0) * 255.0;
                        image::GrayImage::from_fn(grey.width(), grey.height(), |x, y| {
                            image::Luma([if f32::from(grey.get_pixel(x, y).0[0]) >= level { 255 } else { 0 }])
                        })
                    }
                    _ => grey,
                };
                look.opacity = Some(write(dir, &format!("look{k}_opacity.png"), grey.clone().into())?);
                opacity = Some(grey);
            }
            None => {
                look.constant_opacity = match m.alpha_mode {
                    AlphaMode::Mask { cutoff } => f32::from(u8::from(m.opacity >= cutoff)),
                    _ => m.opacity.clamp(0.0, 1.0),
                };
            }
        }
    }
    let colour = colour.map(|c| c.to_rgb8());
    if let Some(c) = &colour {
        look.texture = Some(write(dir, &format!("look{k}_colour.png"), c.clone().into())?);
    }
    if let Some(alpha) = &opacity {
        let rgb = match &colour {
            Some(c) => image::imageops::resize(c, alpha.width(), alpha.height(), image::imageops::FilterType::Nearest),
            None => {
                let s = m.base_color.map(crate::colour::to_srgb);
                image::RgbImage::from_pixel(alpha.width(), alpha.height(), image::Rgb(s))
            }
        };
        let rgba = image::RgbaImage::from_fn(alpha.width(), alpha.height(), |x, y| {
            let [r, g, b] = rgb.get_pixel(x, y).0;
            image::Rgba([r, g, b, alpha.get_pixel(x, y).0[0]])
        });
        look.rgba = Some(write(dir, &format!("look{k}_rgba.png"), rgba.into())?);
    }
    Ok(look)
}

/// `grey` resampled (bilinear) to at least `side` texels on its shorter side, if smaller.
fn at_least(grey: image::GrayImage, side: u32) -> image::GrayImage {
    let short = grey.width().min(grey.height()).max(1);
    if short >= side {
        return grey;
    }
    let scale = side.div_ceil(short);
    image::imageops::resize(&grey, grey.width() * scale, grey.height() * scale, image::imageops::FilterType::Triangle)
}

/// Writes `image` as `dir/name` (PNG) unless the same bytes are there, and returns its path.
fn write(dir: &Path, name: &str, image: image::DynamicImage) -> Result<PathBuf> {
    let path = dir.join(name);
    crate::output::write_unless_same(&path, &crate::mesh::images::png_bytes(&image, path.display())?)?;
    Ok(path)
}
