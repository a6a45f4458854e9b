//! Runs windcap's linkage on a condensed dissimilarity matrix from a file, for the SciPy
//! oracle tests and benchmarks (`tools/tests/test_linkage_scipy.py`).
//!
//! `linkage MATRIX.f64 N ward|average OUT.json`: MATRIX.f64 holds the `N (N - 1) / 2`
//! dissimilarities as little-endian f64 (numpy's `tofile`); OUT.json gets the `N - 1` rows
//! `[a, b, height, count]` in SciPy's convention, and the seconds the linkage took.

use std::time::Instant;

use windcap::cluster::linkage::{Linkage, compute_linkage};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 5, "usage: linkage MATRIX.f64 N ward|average OUT.json");
    // Read straight into the matrix, so the file's bytes are not held beside it.
    let file = std::fs::File::open(&args[1])?;
    // As windcap's own distance stage allocates it (huge pages asked for).
    let mut condensed = windcap::numeric::zeroed_matrix(file.metadata()?.len() as usize / 8);
    let mut file = std::io::BufReader::new(file);
    let mut word = [0u8; 8];
    for v in condensed.iter_mut() {
        std::io::Read::read_exact(&mut file, &mut word)?;
        *v = f64::from_le_bytes(word);
    }
    let n: usize = args[2].parse()?;
    let method = match args[3].as_str() {
        "ward" => Linkage::Ward,
        "average" => Linkage::Average,
        other => anyhow::bail!("unknown method {other}"),
    };
    let start = Instant::now();
    let merges = compute_linkage(&mut condensed, n, method)?;
    let seconds = start.elapsed().as_secs_f64();
    let rows: Vec<(usize, usize, f64, usize)> = merges.iter().map(|m| (m.a, m.b, m.height, m.count)).collect();
    std::fs::write(&args[4], serde_json::to_vec(&serde_json::json!({ "linkage": rows, "seconds": seconds }))?)?;
    Ok(())
}
