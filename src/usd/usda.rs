//! Writing `.usda` text: numbers, tuples, arrays and an indenting line writer.
//!
//! Numbers are written in their shortest form that reads back to the same value (Rust's
//! `Display` for `f32` and `f64`), negative zero as `0`: the same values always give the same
//! bytes, so files diff line by line. Quaternions are written real part first, `(w, x, y, z)`,
//! as USD's text format has them.

use std::fmt::Write;

use nalgebra::{UnitQuaternion, Vector3};

/// `x` in its shortest round-trip form.
pub fn f64_text(x: f64) -> String {
    format!("{}", x + 0.0)
}

/// `x` as an `f32` in its shortest round-trip form.
pub fn f32_text(x: f64) -> String {
    format!("{}", x as f32 + 0.0)
}

/// `(x, y, z)` in single precision.
pub fn float3(v: &Vector3<f64>) -> String {
    format!("({}, {}, {})", f32_text(v.x), f32_text(v.y), f32_text(v.z))
}

/// `(w, x, y, z)` in single precision.
pub fn quatf(q: &UnitQuaternion<f64>) -> String {
    let q = q.quaternion();
    format!("({}, {}, {}, {})", f32_text(q.w), f32_text(q.i), f32_text(q.j), f32_text(q.k))
}

/// The `matrix4d` of rotating by `rotation`, then translating, in USD's row-vector convention
/// (a point is a row vector on the left; the translation is the last row).
pub fn matrix4d(rotation: &UnitQuaternion<f64>, translation: &Vector3<f64>) -> String {
    // Entries within 1e-12 of 0 are rounding of an exact 0 (cos of a right angle): written as 0.
    let m = rotation.to_rotation_matrix().matrix().map(|x| if x.abs() < 1e-12 { 0.0 } else { x });
    let mut s = String::from("( ");
    for i in 0..3 {
        // Row i of the row-vector matrix is column i of the column-vector rotation.
        let _ = write!(s, "({}, {}, {}, 0), ", f64_text(m[(0, i)]), f64_text(m[(1, i)]), f64_text(m[(2, i)]));
    }
    let _ = write!(s, "({}, {}, {}, 1) )", f64_text(translation.x), f64_text(translation.y), f64_text(translation.z));
    s
}

/// The `matrix4d` of the column-vector matrix `m`, in USD's row-vector convention (its
/// transpose).
pub fn matrix4d_of(m: &nalgebra::Matrix4<f64>) -> String {
    let rows: Vec<String> = (0..4)
        .map(|i| {
            format!(
                "({}, {}, {}, {})",
                f64_text(m[(0, i)]),
                f64_text(m[(1, i)]),
                f64_text(m[(2, i)]),
                f64_text(m[(3, i)])
            )
        })
        .collect();
    format!("( {} )", rows.join(", "))
}

/// `(x, y)` in single precision.
pub fn float2(v: [f32; 2]) -> String {
    format!("({}, {})", v[0] + 0.0, v[1] + 0.0)
}

/// `(x, y, z)` of an `f32` triple.
pub fn float3_of(v: [f32; 3]) -> String {
    format!("({}, {}, {})", v[0] + 0.0, v[1] + 0.0, v[2] + 0.0)
}

/// `[(x, y, z), ...]` of `f32` triples, as [`float3_of`] writes each, into one string (a
/// mesh's millions of numbers are not each made a string of their own).
pub fn float3_array(values: &[[f32; 3]]) -> String {
    let mut s = String::with_capacity(2 + values.len() * 36);
    s.push('[');
    for (i, v) in values.iter().enumerate() {
        let sep = if i > 0 { ", " } else { "" };
        let _ = write!(s, "{sep}({}, {}, {})", v[0] + 0.0, v[1] + 0.0, v[2] + 0.0);
    }
    s.push(']');
    s
}

/// `[(x, y), ...]` of `f32` pairs, as [`float2`] writes each, into one string.
pub fn float2_array(values: &[[f32; 2]]) -> String {
    let mut s = String::with_capacity(2 + values.len() * 24);
    s.push('[');
    for (i, v) in values.iter().enumerate() {
        let sep = if i > 0 { ", " } else { "" };
        let _ = write!(s, "{sep}({}, {})", v[0] + 0.0, v[1] + 0.0);
    }
    s.push(']');
    s
}

/// `[a, b, ...]` of `f32` values in their shortest round-trip form, into one string.
pub fn f32_array(values: &[f32]) -> String {
    let mut s = String::with_capacity(2 + values.len() * 12);
    s.push('[');
    for (i, v) in values.iter().enumerate() {
        let sep = if i > 0 { ", " } else { "" };
        let _ = write!(s, "{sep}{}", v + 0.0);
    }
    s.push(']');
    s
}

/// `[a, b, c]` of already formatted items.
pub fn array(items: impl IntoIterator<Item = String>) -> String {
    let items: Vec<String> = items.into_iter().collect();
    format!("[{}]", items.join(", "))
}

/// `"text"` with quotes and backslashes escaped.
pub fn quoted(text: &str) -> String {
    format!("\"{}\"", text.replace('\\', "\\\\").replace('"', "\\\""))
}

/// The clip's timing as a stage holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    pub start_time_code: i64,
    pub frames: usize,
    pub fps: f64,
}

/// Writes the `#usda 1.0` header and the layer's metadata (keys in sorted order): the default
/// prim, `doc`, Y up in metres and, when given, the timing.
pub fn write_header(l: &mut Lines, default_prim: &str, doc: &str, timing: Option<Timing>) {
    l.line("#usda 1.0").open("(");
    l.line(format!("defaultPrim = {}", quoted(default_prim)));
    l.line(format!("doc = {}", quoted(doc)));
    if let Some(t) = timing {
        l.line(format!("endTimeCode = {}", t.start_time_code + t.frames.saturating_sub(1) as i64));
        l.line(format!("framesPerSecond = {}", f64_text(t.fps)));
    }
    l.line("metersPerUnit = 1");
    if let Some(t) = timing {
        l.line(format!("startTimeCode = {}", t.start_time_code));
        l.line(format!("timeCodesPerSecond = {}", f64_text(t.fps)));
    }
    l.line("upAxis = \"Y\"");
    l.close(")").line("");
}

/// Lines of text at a growing and shrinking indent of four spaces.
#[derive(Debug, Default)]
pub struct Lines {
    text: String,
    depth: usize,
}

impl Lines {
    /// Writes one line at the current indent.
    pub fn line(&mut self, line: impl AsRef<str>) -> &mut Self {
        let line = line.as_ref();
        if !line.is_empty() {
            for _ in 0..self.depth {
                self.text.push_str("    ");
            }
            self.text.push_str(line);
        }
        self.text.push('\n');
        self
    }

    /// Writes `line` and indents what follows.
    pub fn open(&mut self, line: impl AsRef<str>) -> &mut Self {
        self.line(line);
        self.depth += 1;
        self
    }

    /// Unindents and writes `line`.
    pub fn close(&mut self, line: impl AsRef<str>) -> &mut Self {
        self.depth = self.depth.saturating_sub(1);
        self.line(line)
    }

    pub fn into_text(self) -> String {
        self.text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_and_transforms() {
        assert_eq!(f64_text(-0.0), "0");
        assert_eq!(f64_text(0.1), "0.1");
        assert_eq!(f32_text(1.0 / 3.0), "0.33333334");
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        assert_eq!(quatf(&q), "(0.70710677, 0, 0, 0.70710677)");
        // A quarter turn about Z takes +X to +Y: row 0 of the row-vector matrix is (0, 1, 0).
        let m = matrix4d(&q, &Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(m, "( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (1, 2, 3, 1) )");
        assert_eq!(quoted("a \"b\" \\"), "\"a \\\"b\\\" \\\\\"");
        let mut l = Lines::default();
        l.open("def X \"a\"").line("{").close("}");
        assert_eq!(l.into_text(), "def X \"a\"\n    {\n}\n");
    }
}
