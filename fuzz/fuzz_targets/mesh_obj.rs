//! The OBJ reader (through tobj) on any bytes: an error or a mesh, never a panic or a hang.
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = windcap::mesh::read_mesh(&common::scratch("input.obj", data));
});
