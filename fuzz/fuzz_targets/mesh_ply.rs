//! The PLY reader (ASCII and binary, through ply-rs-bw) on any bytes.
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = windcap::mesh::read_mesh(&common::scratch("input.ply", data));
});
