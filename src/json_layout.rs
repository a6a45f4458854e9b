//! The layout of the JSON files windcap writes ([`crate::output::write_json`]): serde_json's
//! pretty layout, except that an array of plain values (numbers, strings, booleans, nulls) is
//! written on one line, `[0.5, 1.0, 2.0]`, instead of a line per value. A transform, a pixel
//! position or a list of names then takes a line, not a screenful.
//!
//! serde_json asks the formatter for each array element before it writes it, so whether an
//! array is plain is known only at its first element: the separator and line break before an
//! element are held back until the element begins, and written as a plain value or a nested
//! one needs them.

use std::io::{self, Write};

use serde_json::ser::Formatter;

const INDENT: &[u8] = b"  ";

/// One array or object being written.
#[derive(Debug)]
struct Open {
    array: bool,
    /// Whether an element or field has been written (the closing bracket then goes on a line
    /// of its own, for an object or an array of nested values).
    any: bool,
    /// An array that holds objects or arrays: one per line.
    nested: bool,
    /// An array element announced but not yet begun, and whether it is the first.
    pending: Option<bool>,
}

/// The formatter: see the module's documentation.
#[derive(Debug, Default)]
pub struct Layout {
    open: Vec<Open>,
}

impl Layout {
    fn indent<W: ?Sized + Write>(&self, w: &mut W, depth: usize) -> io::Result<()> {
        (0..depth).try_for_each(|_| w.write_all(INDENT))
    }

    /// Before a plain value: the held-back separator, inline.
    fn plain<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        let depth = self.open.len();
        let Some(top) = self.open.last_mut() else { return Ok(()) };
        let Some(first) = top.pending.take() else { return Ok(()) };
        top.any = true;
        match (top.nested, first) {
            (false, true) => Ok(()),
            (false, false) => w.write_all(b", "),
            (true, first) => {
                w.write_all(if first { b"\n" } else { b",\n" })?;
                self.indent(w, depth)
            }
        }
    }

    /// Before an object or array: the held-back separator, and a line of its own.
    fn nested<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        let depth = self.open.len();
        let Some(top) = self.open.last_mut() else { return Ok(()) };
        let Some(first) = top.pending.take() else { return Ok(()) };
        top.any = true;
        top.nested = true;
        w.write_all(if first { b"\n" } else { b",\n" })?;
        self.indent(w, depth)
    }

    fn begin<W: ?Sized + Write>(&mut self, w: &mut W, array: bool) -> io::Result<()> {
        self.nested(w)?;
        self.open.push(Open { array, any: false, nested: !array, pending: None });
        w.write_all(if array { b"[" } else { b"{" })
    }

    fn end<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        let open = self.open.pop().expect("an open array or object");
        if open.any && open.nested {
            w.write_all(b"\n")?;
            self.indent(w, self.open.len())?;
        }
        w.write_all(if open.array { b"]" } else { b"}" })
    }
}

/// Every plain value goes through [`Layout::plain`] first.
macro_rules! plain {
    ($($name:ident($t:ty)),* $(,)?) => {
        $(fn $name<W: ?Sized + Write>(&mut self, w: &mut W, value: $t) -> io::Result<()> {
            self.plain(w)?;
            serde_json::ser::CompactFormatter.$name(w, value)
        })*
    };
}

impl Formatter for Layout {
    plain!(
        write_bool(bool),
        write_i8(i8),
        write_i16(i16),
        write_i32(i32),
        write_i64(i64),
        write_i128(i128),
        write_u8(u8),
        write_u16(u16),
        write_u32(u32),
        write_u64(u64),
        write_u128(u128),
        write_f32(f32),
        write_f64(f64),
        write_number_str(&str),
        write_raw_fragment(&str),
    );

    fn write_null<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.plain(w)?;
        w.write_all(b"null")
    }

    fn begin_string<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.plain(w)?;
        w.write_all(b"\"")
    }

    fn begin_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.begin(w, true)
    }

    fn end_array<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.end(w)
    }

    fn begin_array_value<W: ?Sized + Write>(&mut self, _w: &mut W, first: bool) -> io::Result<()> {
        if let Some(top) = self.open.last_mut() {
            top.pending = Some(first);
        }
        Ok(())
    }

    fn end_array_value<W: ?Sized + Write>(&mut self, _w: &mut W) -> io::Result<()> {
        Ok(())
    }

    fn begin_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.begin(w, false)
    }

    fn end_object<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.end(w)
    }

    fn begin_object_key<W: ?Sized + Write>(&mut self, w: &mut W, first: bool) -> io::Result<()> {
        if let Some(top) = self.open.last_mut() {
            top.any = true;
        }
        w.write_all(if first { b"\n" } else { b",\n" })?;
        self.indent(w, self.open.len())
    }

    fn begin_object_value<W: ?Sized + Write>(&mut self, w: &mut W) -> io::Result<()> {
        w.write_all(b": ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(value: &serde_json::Value) -> String {
        let mut bytes = Vec::new();
        serde::Serialize::serialize(value, &mut serde_json::Serializer::with_formatter(&mut bytes, Layout::default()))
            .unwrap();
        String::from_utf8(bytes).unwrap()
    }

    #[test]
    fn plain_arrays_take_a_line_and_nested_values_a_line_each() {
        let v = serde_json::json!({
            "name": "trunk",
            "at": [0.5, 1.0, -2.0],
            "empty": [],
            "none": {},
            "names": ["a", "b"],
            "frames": [[1, 2], [3, 4]],
            "joints": [{"t": [0.0], "k": null}, {"t": [], "k": true}]
        });
        let text = layout(&v);
        // (serde_json's map writes its keys in order.)
        let want = r#"{
  "at": [0.5, 1.0, -2.0],
  "empty": [],
  "frames": [
    [1, 2],
    [3, 4]
  ],
  "joints": [
    {
      "k": null,
      "t": [0.0]
    },
    {
      "k": true,
      "t": []
    }
  ],
  "name": "trunk",
  "names": ["a", "b"],
  "none": {}
}"#;
        assert_eq!(text, want);
        // The same value read back.
        assert_eq!(serde_json::from_str::<serde_json::Value>(&text).unwrap(), v);
    }
}
