//! Times windcap's composite distance accumulation on synthetic tracks, for
//! `tools/bench_clustering.py`: `distance_bench FEATURES FRAMES [rigid|product|sum|position]`
//! prints the seconds (the default distance, rigid, unless named).
//!
//! The tracks are random walks, seeded, with one group motion per ten features, so that frames
//! differ and no term is degenerate.

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use windcap::cluster::distance::{Composite, Paths, compute_distances};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 3 || args.len() == 4, "usage: distance_bench FEATURES FRAMES [DISTANCE]");
    let composite = match args.get(3).map_or("rigid", String::as_str) {
        "rigid" => Composite::Rigid,
        "product" => Composite::Product,
        "sum" => Composite::Sum,
        "position" => Composite::Position,
        other => anyhow::bail!("unknown distance {other}"),
    };
    let (n, frames): (usize, usize) = (args[1].parse()?, args[2].parse()?);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut x: Vec<Vec<f32>> = vec![(0..n).map(|_| rng.random::<f32>() * 600.0).collect()];
    let mut y: Vec<Vec<f32>> = vec![(0..n).map(|_| rng.random::<f32>() * 400.0).collect()];
    for t in 1..frames {
        let group: Vec<(f32, f32)> =
            (0..n.div_ceil(10)).map(|_| (rng.random::<f32>() * 4.0 - 2.0, rng.random::<f32>() * 4.0 - 2.0)).collect();
        let (px, py) = (&x[t - 1], &y[t - 1]);
        let nx = (0..n).map(|i| px[i] + group[i / 10].0 + rng.random::<f32>() * 0.5).collect();
        let ny = (0..n).map(|i| py[i] + group[i / 10].1 + rng.random::<f32>() * 0.5).collect();
        x.push(nx);
        y.push(ny);
    }
    let paths = Paths { x, y };
    let start = Instant::now();
    let d = compute_distances(&paths, composite, 2.0)?;
    println!("{:.4}", start.elapsed().as_secs_f64());
    eprintln!("{} pairs, {} frames rejected", d.condensed.len(), d.rejected_frames.len());
    Ok(())
}
