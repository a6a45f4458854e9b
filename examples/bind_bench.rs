//! Times windcap's binding and skinning, for `tools/bench_bind.py`:
//! `bind_bench SKELETON_USDA MESH FRAMES` binds MESH to the captured skeleton (4 influences, fit
//! to its height), then skins it at FRAMES frames spread over the clip; and binds it by its own
//! structure (the plant graph, the retargeted skeleton, its weights). Prints a JSON line with the
//! points, bones, the binding's seconds, the skinning's seconds per frame and the structure
//! binding's seconds.

use std::time::Instant;

use windcap::plant::compute_plant_graph;
use windcap::skin::bind::{Placement, bind_model, bones, compute_placement};
use windcap::skin::lbs::skinned_frame;
use windcap::skin::retarget::{compute_structure_weights, match_branches, retarget};
use windcap::skin::weights::WeightOptions;
use windcap::usd::skel_read::read_skeleton_asset;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 4, "usage: bind_bench SKELETON_USDA MESH FRAMES");
    let skeleton = read_skeleton_asset(std::path::Path::new(&args[1]))?;
    let model = windcap::mesh::read_mesh(std::path::Path::new(&args[2]))?;
    let frames: usize = args[3].parse()?;
    // Placed on the mesh as `windcap bind` places it.
    let world_from_skel = compute_placement(&skeleton, &model, &Placement::Height)?;
    let skeleton = skeleton.placed(&world_from_skel).ok_or_else(|| anyhow::anyhow!("the fit is not a similarity"))?;
    let start = Instant::now();
    let bound = bind_model(&skeleton, &model, &WeightOptions::default())?;
    let bind_s = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let mut checksum = 0.0f64;
    for k in 0..frames {
        let clip = skeleton.frames();
        let f = k * (clip - 1) / frames.max(2).saturating_sub(1).max(1);
        let skinned = skinned_frame(&skeleton, &model, &bound, f.min(clip - 1));
        checksum += skinned.iter().flatten().map(|p| p[1] as f64).sum::<f64>();
    }
    let lbs_s = start.elapsed().as_secs_f64() / frames as f64;
    let start = Instant::now();
    let graph = compute_plant_graph(&model)?;
    let drives = match_branches(&graph, &skeleton);
    let own = retarget(&graph, &skeleton, &drives);
    let weights = compute_structure_weights(&graph);
    let structure_s = start.elapsed().as_secs_f64();
    checksum += own.joints.len() as f64 + weights.len() as f64;
    println!(
        "{{\"points\": {}, \"bones\": {}, \"influences\": 4, \"bind_s\": {bind_s}, \"lbs_s_per_frame\": {lbs_s}, \"structure_s\": {structure_s}, \"checksum\": {checksum}}}",
        model.point_count(),
        bones(&skeleton).len()
    );
    Ok(())
}
