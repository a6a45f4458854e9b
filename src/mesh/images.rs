//! A model's images made files that outputs can refer to by a relative path with no `..`:
//! an image already inside the output's folder is used where it is; any other (a texture in
//! the asset library, an image embedded in a GLB) is written into a folder beside the output,
//! once per distinct image, under its own file name (numbered where two differ).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::mesh::{Image, Material, Model};

/// `model` with every image a file inside `out_dir`: those outside it copied, and embedded
/// ones written, into `out_dir/folder/`; `model` itself when every image is already inside.
pub fn place_images<'a>(model: &'a Model, out_dir: &Path, folder: &str) -> Result<Cow<'a, Model>> {
    let root = std::fs::canonicalize(out_dir).map_err(|e| Error::io(out_dir, "resolve", e))?;
    let all_inside =
        model.meshes.iter().filter_map(|m| m.material.as_ref()).flat_map(Material::images).all(|i| inside(i, &root));
    if all_inside {
        return Ok(Cow::Borrowed(model));
    }
    let mut out = model.clone();
    place_images_in(&mut out, out_dir, folder)?;
    Ok(Cow::Owned(out))
}

fn inside(image: &Image, root: &Path) -> bool {
    image.path().is_some_and(|p| std::fs::canonicalize(p).is_ok_and(|c| c.starts_with(root)))
}

/// [`place_images`] in place: no copy of the geometry (a million-point mesh is not cloned for
/// its textures' sake).
pub fn place_images_in(model: &mut Model, out_dir: &Path, folder: &str) -> Result<()> {
    let root = std::fs::canonicalize(out_dir).map_err(|e| Error::io(out_dir, "resolve", e))?;
    let inside = |image: &Image| inside(image, &root);
    let mut placed: Vec<(Image, PathBuf)> = Vec::new();
    let mut taken: BTreeMap<String, usize> = BTreeMap::new();
    let mut place = |image: &Image| -> Result<Image> {
        if inside(image) {
            return Ok(image.clone());
        }
        if let Some((_, at)) = placed.iter().find(|(i, _)| i == image) {
            return Ok(Image::File(at.clone()));
        }
        let bytes = image.bytes()?;
        let name = image.file_name();
        let n = taken.entry(name.clone()).or_insert(0);
        *n += 1;
        let name = match *n {
            1 => name,
            k => match name.rsplit_once('.') {
                Some((stem, ext)) => format!("{stem}_{k}.{ext}"),
                None => format!("{name}_{k}"),
            },
        };
        let at = out_dir.join(folder).join(&name);
        crate::output::write_unless_same(&at, &bytes)?;
        placed.push((image.clone(), at.clone()));
        Ok(Image::File(at))
    };
    for image in model.meshes.iter_mut().filter_map(|m| m.material.as_mut()).flat_map(Material::images_mut) {
        *image = place(image)?;
    }
    Ok(())
}

/// `name` as a file name's stem: letters, digits, `-` and `_` only.
pub fn file_stem(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// `image` encoded as a PNG; an error names `what` it is.
pub fn png_bytes(image: &image::DynamicImage, what: impl std::fmt::Display) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::invalid(what, format!("cannot be encoded as a PNG: {e}")))?;
    Ok(bytes)
}

/// The opacity an image gives as a texture of its own: its alpha where it has one, else its
/// first channel (a grey map).
pub fn opacity_channel(image: &image::DynamicImage) -> image::GrayImage {
    let rgba = image.to_rgba8();
    let has_alpha = image.color().has_alpha();
    image::GrayImage::from_fn(rgba.width(), rgba.height(), |x, y| {
        let p = rgba.get_pixel(x, y).0;
        image::Luma([if has_alpha { p[3] } else { p[0] }])
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    fn textured(images: [Image; 2]) -> Model {
        let [a, b] = images;
        let mesh = |name: &str, image: Image| Mesh {
            name: name.into(),
            material: Some(Material { name: name.into(), base_color_texture: Some(image), ..Material::default() }),
            ..Mesh::default()
        };
        Model { meshes: vec![mesh("a", a), mesh("b", b)] }
    }

    #[test]
    fn inside_kept_outside_copied_embedded_written_and_names_kept_apart() {
        let dir = tempfile::tempdir().unwrap();
        let (library, out) = (dir.path().join("library"), dir.path().join("out"));
        std::fs::create_dir_all(&library).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(library.join("leaf.png"), b"library leaf").unwrap();
        std::fs::write(out.join("bark.png"), b"bark here").unwrap();
        let embedded = Image::Embedded { name: "leaf.png".into(), bytes: b"embedded leaf".as_slice().into() };
        let model = textured([Image::File(library.join("leaf.png")), embedded]);
        let placed = place_images(&model, &out, "plant_textures").unwrap();
        let file = |k: usize| placed.meshes[k].material.as_ref().unwrap().base_color_texture.clone().unwrap();
        assert_eq!(std::fs::read(file(0).path().unwrap()).unwrap(), b"library leaf");
        assert_eq!(std::fs::read(file(1).path().unwrap()).unwrap(), b"embedded leaf");
        assert_ne!(file(0), file(1), "two different images of one name are written apart");
        assert!(file(0).path().unwrap().starts_with(out.join("plant_textures")));
        let already = textured([Image::File(out.join("bark.png")), file(1)]);
        let kept = place_images(&already, &out, "t").unwrap();
        assert!(matches!(kept, Cow::Borrowed(_)), "nothing to place, nothing copied");
        assert_eq!(
            kept.meshes[0].material.as_ref().unwrap().base_color_texture,
            Some(Image::File(out.join("bark.png")))
        );
        assert!(!out.join("t").exists(), "images already inside the output's folder are not copied");
    }
}
