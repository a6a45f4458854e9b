//! Image sequences: a folder of frames in natural order, or a printf-style pattern
//! (`plate.%04d.exr`, `plate.%d.png`, `plate.####.exr`) with an optional frame range.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result, option_ref};
use crate::footage::image::{IMAGE_EXTENSIONS, is_image};

/// An inclusive range of frame numbers, `1001-1100` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRange {
    /// The first frame number.
    pub first: i64,
    /// The last frame number, inclusive.
    pub last: i64,
}

impl std::str::FromStr for FrameRange {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}' is not a frame range: write FIRST-LAST, for example 1001-1100");
        let (a, b) = match s.find('-').filter(|&i| i > 0) {
            Some(i) => (&s[..i], &s[i + 1..]),
            None => (s, s),
        };
        let first: i64 = a.trim().parse().map_err(|_| bad())?;
        let last: i64 = b.trim().parse().map_err(|_| bad())?;
        if last < first {
            return Err(format!("frame range {s} ends before it starts"));
        }
        Ok(Self { first, last })
    }
}

/// Frame files in order and the frame number of the first.
#[derive(Debug, Clone)]
pub struct Sequence {
    pub paths: Vec<PathBuf>,
    pub first_frame: i64,
}

/// A frame pattern: the folder, the text before and after the frame number, its padding.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    dir: PathBuf,
    prefix: String,
    suffix: String,
    padding: usize,
}

impl Pattern {
    /// Reads a pattern from the file-name part of `spec`, or `None` if it has no frame field.
    pub fn parse(spec: &Path) -> Option<Self> {
        let name = spec.file_name()?.to_str()?;
        let dir = spec.parent().map(Path::to_path_buf).unwrap_or_default();
        if let Some(start) = name.find('%') {
            let rest = &name[start + 1..];
            let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
            let after = &rest[digits.len()..];
            if let Some(suffix) = after.strip_prefix('d') {
                let padding = if digits.is_empty() { 1 } else { digits.parse().ok()? };
                return Some(Self { dir, prefix: name[..start].to_string(), suffix: suffix.to_string(), padding });
            }
            return None;
        }
        let start = name.find('#')?;
        let padding = name[start..].chars().take_while(|&c| c == '#').count();
        Some(Self { dir, prefix: name[..start].to_string(), suffix: name[start + padding..].to_string(), padding })
    }

    fn path_of(&self, frame: i64) -> PathBuf {
        let number = if frame < 0 {
            format!("-{:0width$}", -frame, width = self.padding)
        } else {
            format!("{frame:0width$}", width = self.padding)
        };
        self.dir.join(format!("{}{number}{}", self.prefix, self.suffix))
    }

    fn shown(&self) -> String {
        self.dir.join(format!("{}%0{}d{}", self.prefix, self.padding, self.suffix)).display().to_string()
    }

    /// The frame number in `file_name` if it matches this pattern.
    fn frame_of(&self, file_name: &str) -> Option<i64> {
        let middle = file_name.strip_prefix(&self.prefix)?.strip_suffix(&self.suffix)?;
        let digits = middle.strip_prefix('-').unwrap_or(middle);
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) || digits.len() < self.padding {
            return None;
        }
        // A padded field never has more digits than it needs, except for numbers that overflow it.
        if digits.len() > self.padding && digits.starts_with('0') {
            return None;
        }
        middle.parse().ok()
    }

    /// The frame files of this pattern: every frame of `range`, or every matching file in its
    /// folder. A gap in the numbers is a missing frame and an error.
    pub fn resolve(&self, range: Option<FrameRange>) -> Result<Sequence> {
        if !is_image(Path::new(&format!("frame{}", self.suffix))) {
            return Err(Error::not_supported(
                self.shown(),
                format!("unknown image extension; windcap reads {}", IMAGE_EXTENSIONS.join(", ")),
            ));
        }
        let (first, last) = match range {
            Some(r) => (r.first, r.last),
            None => {
                let dir = if self.dir.as_os_str().is_empty() { Path::new(".") } else { &self.dir };
                let mut numbers = Vec::new();
                for entry in read_dir(dir)? {
                    if let Some(n) = entry.file_name().to_str().and_then(|n| self.frame_of(n)) {
                        numbers.push(n);
                    }
                }
                match (numbers.iter().min(), numbers.iter().max()) {
                    (Some(&a), Some(&b)) => (a, b),
                    _ => return Err(Error::invalid(self.shown(), "no frame matches this pattern")),
                }
            }
        };
        let paths: Vec<PathBuf> = (first..=last).map(|f| self.path_of(f)).collect();
        let missing: Vec<&PathBuf> = paths.iter().filter(|p| !p.is_file()).collect();
        if let Some(m) = missing.first() {
            return Err(Error::invalid(
                m.display(),
                format!("missing frame ({} of frames {first}-{last} of {} are missing)", missing.len(), self.shown()),
            ));
        }
        Ok(Sequence { paths, first_frame: first })
    }
}

fn read_dir(dir: &Path) -> Result<Vec<std::fs::DirEntry>> {
    std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, "list the folder", e))?
        .map(|e| e.map_err(|e| Error::io(dir, "list the folder", e)))
        .collect()
}

/// The trailing frame number of a file stem: `plate.1001` gives 1001.
fn trailing_number(stem: &str) -> Option<i64> {
    let digits = stem.bytes().rev().take_while(u8::is_ascii_digit).count();
    stem[stem.len() - digits..].parse().ok()
}

/// The image files of `dir` in natural order (`f_2` before `f_10`); hidden files and files of
/// other kinds are ignored. With `range`, only frames whose trailing number lies in it.
pub fn list_directory(dir: &Path, range: Option<FrameRange>) -> Result<Sequence> {
    let mut names: Vec<String> = read_dir(dir)?
        .into_iter()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| !n.starts_with('.') && is_image(Path::new(n)))
        .collect();
    names.sort_by(|a, b| natord::compare(a, b));
    if names.is_empty() {
        return Err(Error::invalid(
            dir.display(),
            format!("the folder holds no frames ({} files)", IMAGE_EXTENSIONS.join(", ")),
        ));
    }
    let numbers: Option<Vec<i64>> =
        names.iter().map(|n| Path::new(n).file_stem().and_then(|s| s.to_str()).and_then(trailing_number)).collect();
    let (names, first_frame) = match (numbers, range) {
        (Some(numbers), Some(r)) => {
            let kept: Vec<(String, i64)> =
                names.into_iter().zip(numbers).filter(|(_, n)| (r.first..=r.last).contains(n)).collect();
            if kept.len() as i64 != r.last - r.first + 1 {
                return Err(Error::invalid(
                    dir.display(),
                    format!("frames {}-{} asked for, {} of them found", r.first, r.last, kept.len()),
                ));
            }
            (kept.into_iter().map(|(n, _)| n).collect(), r.first)
        }
        (None, Some(_)) => {
            return Err(Error::invalid(
                dir.display(),
                format!(
                    "{} needs numbered frame files (name.1001.png); these names have no frame numbers",
                    option_ref("frames")
                ),
            ));
        }
        (Some(numbers), None) => (names, numbers[0]),
        (None, None) => (names, 0),
    };
    Ok(Sequence { paths: names.into_iter().map(|n| dir.join(n)).collect(), first_frame })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_printf_and_hash_patterns() {
        let p = Pattern::parse(Path::new("shot/plate.%04d.exr")).unwrap();
        assert_eq!(p.path_of(7), Path::new("shot/plate.0007.exr"));
        assert_eq!(p.path_of(12345), Path::new("shot/plate.12345.exr"));
        let h = Pattern::parse(Path::new("plate.####.png")).unwrap();
        assert_eq!(h, Pattern { dir: PathBuf::new(), prefix: "plate.".into(), suffix: ".png".into(), padding: 4 });
        let d = Pattern::parse(Path::new("f%d.png")).unwrap();
        assert_eq!(d.path_of(3), Path::new("f3.png"));
        assert!(Pattern::parse(Path::new("plain.png")).is_none());
    }

    #[test]
    fn matches_only_correctly_padded_numbers() {
        let p = Pattern::parse(Path::new("plate.%04d.png")).unwrap();
        assert_eq!(p.frame_of("plate.1001.png"), Some(1001));
        assert_eq!(p.frame_of("plate.12345.png"), Some(12345));
        assert_eq!(p.frame_of("plate.001.png"), None);
        assert_eq!(p.frame_of("plate.01001.png"), None);
        assert_eq!(p.frame_of("plate.1001.exr"), None);
    }

    #[test]
    fn frame_ranges() {
        assert_eq!("1001-1100".parse::<FrameRange>().unwrap(), FrameRange { first: 1001, last: 1100 });
        assert_eq!("5".parse::<FrameRange>().unwrap(), FrameRange { first: 5, last: 5 });
        assert!("9-3".parse::<FrameRange>().is_err());
        assert!("a-b".parse::<FrameRange>().is_err());
    }

    #[test]
    fn trailing_numbers() {
        assert_eq!(trailing_number("plate.1001"), Some(1001));
        assert_eq!(trailing_number("f_10"), Some(10));
        assert_eq!(trailing_number("frame"), None);
    }
}
