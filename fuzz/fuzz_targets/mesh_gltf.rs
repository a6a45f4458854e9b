//! The glTF reader on any bytes, as a binary `.glb` or, when it starts with `{`, as a `.gltf`.
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let name = if data.first() == Some(&b'{') { "input.gltf" } else { "input.glb" };
    let _ = windcap::mesh::read_mesh(&common::scratch(name, data));
});
