//! Writing `.usda` text: numbers, tuples, arrays, and [`Lines`], which writes prims,
//! attributes, relationships, time samples and variant sets at a growing and shrinking indent,
//! every bracket balanced in one place.
//!
//! Numbers are written in their shortest form that reads back to the same value (Rust's
//! `Display` for `f64`, the `zmij` crate for the `f32` arrays), negative zero as `0`: the same
//! values always give the same bytes, so files diff line by line. Quaternions are written real part first, `(w, x, y, z)`,
//! as USD's text format has them.

use std::fmt::Write;

use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::model::Transform;
use crate::usd::tokens::{
    END_TIME_CODE, FRAMES_PER_SECOND, METERS_PER_UNIT, START_TIME_CODE, TIME_CODES_PER_SECOND, UP_AXIS,
};

/// `x` in its shortest round-trip form.
pub fn f64_text(x: f64) -> String {
    format!("{}", x + 0.0)
}

/// `x` as an `f32` in its shortest round-trip form.
pub fn f32_text(x: f64) -> String {
    format!("{}", x as f32 + 0.0)
}

/// `(x, y, z)` of an `f32` triple.
pub fn float3(v: [f32; 3]) -> String {
    let mut s = String::new();
    write_float3(&mut s, &v);
    s
}

/// A vector's components in single precision, as USD's `float3` holds them.
pub fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Appends `v` in its shortest round-trip form, negative zero as `0`, positional as `Display`
/// writes it (`1`, `0.25`, `0.0000001`), made by the `zmij` crate: several times faster, and
/// the mesh arrays of a bound plant are millions of numbers. (Where two shortest forms read
/// back the same, `zmij` and `Display` may pick different ones.)
fn push_f32(s: &mut String, v: f32) {
    let v = v + 0.0;
    let mut buffer = zmij::Buffer::new();
    let text = buffer.format(v);
    match text.strip_suffix(".0") {
        Some(whole) => s.push_str(whole),
        // An exponent (tiny or huge values): `Display` writes every digit out.
        None if text.contains('e') => {
            let _ = write!(s, "{v}");
        }
        None => s.push_str(text),
    }
}

fn write_float3(s: &mut String, v: &[f32; 3]) {
    s.push('(');
    push_f32(s, v[0]);
    s.push_str(", ");
    push_f32(s, v[1]);
    s.push_str(", ");
    push_f32(s, v[2]);
    s.push(')');
}

/// `(w, x, y, z)` in single precision.
pub fn quatf(q: &UnitQuaternion<f64>) -> String {
    let q = q.quaternion();
    format!("({}, {}, {}, {})", f32_text(q.w), f32_text(q.i), f32_text(q.j), f32_text(q.k))
}

/// The `matrix4d` of a transform (rotate, then translate). Entries of the rotation within
/// 1e-12 of 0 are rounding of an exact 0 (cos of a right angle) and are written as 0.
pub fn transform_matrix4d(t: &Transform) -> String {
    let m = t.rotation.to_rotation_matrix().matrix().map(|x| if x.abs() < 1e-12 { 0.0 } else { x });
    matrix4d(&m.to_homogeneous().append_translation(&t.translation))
}

/// The `matrix4d` of the column-vector matrix `m`, in USD's row-vector convention (its
/// transpose: a point is a row vector on the left; the translation is the last row).
pub fn matrix4d(m: &Matrix4<f64>) -> String {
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

/// `[a, b, ...]` with each item written by `write`, into one string (a mesh's millions of
/// numbers are not each made a string of their own).
pub fn array_of<T: Sync>(items: &[T], write: impl Fn(&mut String, &T) + Sync) -> String {
    let write_run = |run: &[T]| {
        let mut s = String::with_capacity(run.len() * 12);
        for (i, v) in run.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            write(&mut s, v);
        }
        s
    };
    // A mesh's millions of numbers are formatted in runs on every core, joined in order.
    let runs: Vec<String> = match items.len() {
        n if n > 4 * ARRAY_RUN => items.par_chunks(ARRAY_RUN).map(write_run).collect(),
        _ => vec![write_run(items)],
    };
    let mut s = String::with_capacity(2 + runs.iter().map(|r| r.len() + 2).sum::<usize>());
    s.push('[');
    for (i, run) in runs.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push_str(run);
    }
    s.push(']');
    s
}

/// Items of an array formatted together, one task each, when the array is long.
const ARRAY_RUN: usize = 16_384;

/// `[(x, y, z), ...]` of `f32` triples.
pub fn float3_array(values: &[[f32; 3]]) -> String {
    array_of(values, write_float3)
}

/// `[(x, y), ...]` of `f32` pairs.
pub fn float2_array(values: &[[f32; 2]]) -> String {
    array_of(values, |s, v| {
        s.push('(');
        push_f32(s, v[0]);
        s.push_str(", ");
        push_f32(s, v[1]);
        s.push(')');
    })
}

/// `[a, b, ...]` of `f32` values in their shortest round-trip form.
pub fn f32_array(values: &[f32]) -> String {
    array_of(values, |s, v| push_f32(s, *v))
}

/// `[a, b, ...]` of integers.
pub fn int_array(values: &[u32]) -> String {
    array_of(values, |s, v| s.push_str(itoa::Buffer::new().format(*v)))
}

/// `[a, b, c]` of already formatted items.
pub fn array(items: impl IntoIterator<Item = String>) -> String {
    let items: Vec<String> = items.into_iter().collect();
    array_of(&items, |s, v| s.push_str(v))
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
    l.open("customLayerData = {");
    for e in provenance_entries() {
        l.line(e);
    }
    l.close("}");
    l.line(format!("defaultPrim = {}", quoted(default_prim)));
    l.line(format!("doc = {}", quoted(doc)));
    if let Some(t) = timing {
        l.line(format!("{END_TIME_CODE} = {}", t.start_time_code + t.frames.saturating_sub(1) as i64));
        l.line(format!("{FRAMES_PER_SECOND} = {}", f64_text(t.fps)));
    }
    l.line(format!("{METERS_PER_UNIT} = 1"));
    if let Some(t) = timing {
        l.line(format!("{START_TIME_CODE} = {}", t.start_time_code));
        l.line(format!("{TIME_CODES_PER_SECOND} = {}", f64_text(t.fps)));
    }
    l.line(format!("{UP_AXIS} = \"Y\""));
    l.close(")").line("");
}

/// The `windcap` dictionary of a layer's `customLayerData` and a root prim's `assetInfo`: what
/// [`crate::provenance`] records, one entry a line.
pub fn provenance_entries() -> Vec<String> {
    let p = crate::provenance::current();
    let mut out = vec!["dictionary windcap = {".to_string()];
    out.push(format!("    string[] arguments = {}", array(p.arguments.iter().map(|a| quoted(a)))));
    if let Some(s) = &p.source {
        out.push(format!("    string source = {}", quoted(s)));
    }
    out.push(format!("    string version = {}", quoted(&p.windcap)));
    out.push("}".to_string());
    out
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

    /// Writes a prim: `specifier type "name"`, its metadata (one entry a line, in parentheses,
    /// when there is any), and `body` in braces.
    pub fn prim(
        &mut self,
        specifier: Specifier,
        type_name: Option<&str>,
        name: &str,
        metadata: &[Metadata],
        body: impl FnOnce(&mut Lines),
    ) -> &mut Self {
        let head = match type_name {
            Some(t) => format!("{} {t} {}", specifier.keyword(), quoted(name)),
            None => format!("{} {}", specifier.keyword(), quoted(name)),
        };
        if metadata.is_empty() {
            self.line(head).open("{");
        } else {
            self.open(format!("{head} ("));
            self.metadata(metadata);
            self.close(")").open("{");
        }
        body(self);
        self.close("}")
    }

    /// Writes an attribute, `type name = value`, with its metadata in parentheses when there
    /// is any.
    pub fn attr(&mut self, type_name: &str, name: &str, value: impl AsRef<str>, metadata: &[Metadata]) -> &mut Self {
        // Pushed piece by piece: a mesh's value is hundreds of megabytes, copied once.
        for _ in 0..self.depth {
            self.text.push_str("    ");
        }
        for piece in [type_name, " ", name, " = ", value.as_ref()] {
            self.text.push_str(piece);
        }
        if metadata.is_empty() {
            self.text.push('\n');
            return self;
        }
        self.text.push_str(" (\n");
        self.depth += 1;
        self.metadata(metadata);
        self.close(")")
    }

    /// Declares an attribute without a value (a shader output).
    pub fn declare(&mut self, type_name: &str, name: &str) -> &mut Self {
        self.line(format!("{type_name} {name}"))
    }

    /// Writes a relationship to one target path.
    pub fn rel(&mut self, name: &str, target: &str) -> &mut Self {
        self.line(format!("rel {name} = <{target}>"))
    }

    /// Writes an attribute's time samples: `type name.timeSamples = { time: value, ... }`.
    pub fn time_samples(
        &mut self,
        type_name: &str,
        name: &str,
        samples: impl IntoIterator<Item = (i64, String)>,
    ) -> &mut Self {
        self.open(format!("{type_name} {name}.timeSamples = {{"));
        for (time, value) in samples {
            self.line(format!("{time}: {value},"));
        }
        self.close("}")
    }

    /// Writes a variant set `name`, each of `variants` with the body `body` writes for it.
    pub fn variant_set<'v>(
        &mut self,
        name: &str,
        variants: impl IntoIterator<Item = &'v str>,
        mut body: impl FnMut(&mut Lines, &str),
    ) -> &mut Self {
        self.open(format!("variantSet {} = {{", quoted(name)));
        for v in variants {
            self.open(format!("{} {{", quoted(v)));
            body(self, v);
            self.close("}");
        }
        self.close("}")
    }

    fn metadata(&mut self, metadata: &[Metadata]) {
        for m in metadata {
            match m {
                Metadata::Entry(text) => {
                    self.line(text);
                }
                Metadata::Dictionary(key, entries) => {
                    self.open(format!("{key} = {{"));
                    for e in entries {
                        self.line(e);
                    }
                    self.close("}");
                }
            }
        }
    }
}

/// How a prim is specified.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Specifier {
    /// `def`: the prim is defined here.
    Def,
    /// `over`: opinions over a prim defined elsewhere (a reference, a variant).
    Over,
    /// `class`: an abstract prim, not drawn, for other prims to reference (prototypes).
    Class,
}

impl Specifier {
    fn keyword(self) -> &'static str {
        match self {
            Specifier::Def => "def",
            Specifier::Over => "over",
            Specifier::Class => "class",
        }
    }
}

/// One metadata entry of a prim or an attribute.
#[derive(Debug, Clone, PartialEq)]
pub enum Metadata {
    /// `key = value`, written as given.
    Entry(String),
    /// `key = { entry ... }`, one entry a line.
    Dictionary(&'static str, Vec<String>),
}

impl Metadata {
    /// `key = value`.
    pub fn entry(key: &str, value: impl std::fmt::Display) -> Self {
        Metadata::Entry(format!("{key} = {value}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_f32_text_is_shortest_positional_and_reads_back() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut values = vec![0.0, -0.0, 1.0, -2.5, 0.1, 1e-7, 3.4e38, 1.17e-38, 123456.79, 16777216.0];
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = f32::from_bits(state as u32);
            if v.is_finite() {
                values.push(v);
            }
            // Values of a mesh's size too, where the fast path runs.
            values.push((state >> 40) as f32 / 1e6 - 8.0);
        }
        let mut same = 0;
        for &v in &values {
            let mut s = String::new();
            push_f32(&mut s, v);
            let display = format!("{}", v + 0.0);
            assert_eq!(s.parse::<f32>().unwrap().to_bits(), (v + 0.0).to_bits(), "{s} for {v:e}");
            assert!(s.len() <= display.len() && !s.contains('e'), "{s} for {display}");
            same += usize::from(s == display);
        }
        // The same text as `Display` but for ties between two shortest forms.
        assert!(same as f64 > 0.999 * values.len() as f64, "{same} of {}", values.len());
    }

    #[test]
    fn numbers_and_transforms() {
        assert_eq!(f64_text(-0.0), "0");
        assert_eq!(f64_text(0.1), "0.1");
        assert_eq!(f32_text(1.0 / 3.0), "0.33333334");
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        assert_eq!(quatf(&q), "(0.70710677, 0, 0, 0.70710677)");
        // A quarter turn about Z takes +X to +Y: row 0 of the row-vector matrix is (0, 1, 0).
        let m = transform_matrix4d(&Transform { translation: Vector3::new(1.0, 2.0, 3.0), rotation: q });
        assert_eq!(m, "( (0, 1, 0, 0), (-1, 0, 0, 0), (0, 0, 1, 0), (1, 2, 3, 1) )");
        assert_eq!(quoted("a \"b\" \\"), "\"a \\\"b\\\" \\\\\"");
        assert_eq!(int_array(&[1, 22]), "[1, 22]");
        assert_eq!(float3_array(&[[0.5, -0.0, 2.0]]), "[(0.5, 0, 2)]");
        let mut l = Lines::default();
        l.prim(Specifier::Def, Some("Xform"), "a", &[Metadata::entry("kind", quoted("component"))], |l| {
            l.attr("int[]", "x", "[1]", &[Metadata::entry("elementSize", 1)]);
            l.rel("skel:skeleton", "/a/S");
        });
        assert_eq!(
            l.into_text(),
            "def Xform \"a\" (\n    kind = \"component\"\n)\n{\n    int[] x = [1] (\n        elementSize = 1\n    )\n    rel skel:skeleton = </a/S>\n}\n"
        );
    }
}
