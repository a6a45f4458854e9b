"""Benchmark: windcap's linkage (its nearest-neighbour chain) against fastcluster and SciPy on the same condensed
matrices, and windcap's distance accumulation.

    .venv/bin/python tools/bench_clustering.py

For n = 200, 2,000 and 10,000 it makes a random non-Euclidean condensed matrix (f64), runs
Ward through windcap (examples/linkage.rs, timing the linkage alone, and /usr/bin/time for its
peak memory), fastcluster.linkage and scipy.cluster.hierarchy.linkage, and prints the times and
the ratios (above 1: windcap faster), each time the best of 3 runs. Then it times the distance
accumulation, the default rigid variant and the paper's product, for 200, 2,000 and 10,000
features over 250 frames (examples/distance_bench.rs; best of 3, of 1 at 10,000), with its peak
memory. Build first: cargo build --release --examples.
"""

import json
import os
import pathlib
import re
import subprocess
import tempfile
import time

import fastcluster
import numpy as np
from scipy.cluster.hierarchy import linkage

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "target" / "release" / "examples"


def windcap_ward(d, n, tmp):
    matrix, out = tmp / "m.f64", tmp / "l.json"
    d.astype("<f8").tofile(matrix)
    res = subprocess.run(["/usr/bin/time", "-v", str(EXAMPLES / "linkage"), str(matrix), str(n), "ward", str(out)],
                         check=True, capture_output=True, text=True)
    peak_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1))
    result = json.loads(out.read_text())
    return result["seconds"], peak_kb / 1024, np.array(result["linkage"])


def distance_run(n, frames, distance):
    res = subprocess.run(["/usr/bin/time", "-v", str(EXAMPLES / "distance_bench"), str(n), str(frames), distance],
                         check=True, capture_output=True, text=True)
    peak_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1))
    return float(res.stdout), peak_kb / 1024


def timed(f):
    t0 = time.perf_counter()
    r = f()
    return time.perf_counter() - t0, r


def main():
    print(f"machine: {os.cpu_count()} cores; fastcluster {fastcluster.__version__}")
    print(f"{'n':>6s} {'windcap s':>10s} {'fastcluster s':>14s} {'scipy s':>9s} {'fc/windcap':>10s} {'scipy/windcap':>13s} {'windcap peak MB':>15s} {'matrix MB':>9s}")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="windcap-bench-cluster-"))
    rng = np.random.default_rng(11)
    for n in [200, 2000, 10000]:
        d = rng.uniform(0.1, 10.0, size=n * (n - 1) // 2)
        runs = [windcap_ward(d, n, tmp) for _ in range(3)]
        wt, peak, ours = min(r[0] for r in runs), max(r[1] for r in runs), runs[0][2]
        fruns = [timed(lambda: fastcluster.linkage(d, method="ward")) for _ in range(3)]
        ft, theirs = min(r[0] for r in fruns), fruns[0][1]
        st = min(timed(lambda: linkage(d, method="ward"))[0] for _ in range(3))
        assert np.allclose(ours[:, 2], theirs[:, 2], rtol=1e-9)
        print(f"{n:6d} {wt:10.3f} {ft:14.3f} {st:9.3f} {ft / wt:10.2f} {st / wt:13.2f} {peak:15.0f} {d.nbytes / 2**20:9.0f}")
    print(f"{'distance':>9s} {'n':>6s} {'frames':>6s} {'seconds':>8s} {'peak MB':>8s} {'matrix MB':>9s}")
    for distance in ["rigid", "product"]:
        for n in [200, 2000, 10000]:
            runs = [distance_run(n, 250, distance) for _ in range(1 if n > 5000 else 3)]
            best, peak = min(r[0] for r in runs), max(r[1] for r in runs)
            print(f"{distance:>9s} {n:6d} {250:6d} {best:8.3f} {peak:8.0f} {n * (n - 1) // 2 * 8 / 2**20:9.0f}")


if __name__ == "__main__":
    main()
