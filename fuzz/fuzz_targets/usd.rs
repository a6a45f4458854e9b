//! The USD readers (through openusd) on any bytes: a plant mesh, a bound plant or patch for
//! rendering, a bound plant's record for scatter, and a skeleton asset (from USD alone: no
//! `.json` beside the scratch file). Text starting with `#usda` is read as
//! `.usda`, anything else as `.usdc`.
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let name = if data.starts_with(b"#usda") { "input.usda" } else { "input.usdc" };
    let path = common::scratch(name, data);
    let _ = windcap::mesh::read_mesh(&path);
    let _ = windcap::render::asset::read_asset(&path);
    let _ = windcap::usd::plant::read_plant_info(&path);
    let _ = windcap::usd::skel_read::read_skeleton_asset(&path);
});
