//! The JSON files windcap reads, on any bytes: tracks.json, hierarchy.json, a skeleton
//! asset's .json and a plane-edits file.
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = windcap::track::read_tracks(&common::scratch("tracks.json", data));
    let _ = windcap::cluster::hierarchy::read_hierarchy(&common::scratch("hierarchy.json", data));
    let _ = windcap::model::json::read_skeleton_json(&common::scratch("skeleton.json", data));
    let _ = windcap::skeleton::plane_edits::read_plane_edits(&common::scratch("edits.json", data));
});
