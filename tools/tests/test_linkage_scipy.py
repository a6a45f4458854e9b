"""Oracle test: windcap's Ward and average linkage equal SciPy's on the same condensed
matrices: the same merges (ties aside) and heights within 1e-9 relative."""

import json
import pathlib
import subprocess

import numpy as np
import pytest
from scipy.cluster.hierarchy import linkage

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "target" / "release" / "examples" / "linkage"


def windcap_linkage(condensed, n, method, tmp_path):
    matrix, out = tmp_path / "m.f64", tmp_path / "l.json"
    np.asarray(condensed, dtype="<f8").tofile(matrix)
    subprocess.run([str(EXAMPLE), str(matrix), str(n), method, str(out)], check=True)
    return np.array(json.loads(out.read_text())["linkage"], dtype=float)


def random_condensed(n, seed, kind):
    rng = np.random.default_rng(seed)
    if kind == "euclidean":
        from scipy.spatial.distance import pdist

        return pdist(rng.normal(size=(n, 3)))
    # Any non-negative dissimilarity, far from Euclidean, as windcap's motion distance is.
    return rng.uniform(0.1, 10.0, size=n * (n - 1) // 2)


@pytest.mark.parametrize("method", ["ward", "average"])
@pytest.mark.parametrize("n,seed,kind", [(2, 1, "uniform"), (7, 2, "uniform"), (60, 3, "uniform"),
                                         (200, 4, "uniform"), (120, 5, "euclidean")])
def test_linkage_equals_scipy(method, n, seed, kind, tmp_path):
    assert EXAMPLE.is_file(), "build the examples: cargo build --release --examples"
    d = random_condensed(n, seed, kind)
    ours = windcap_linkage(d, n, method, tmp_path)
    theirs = linkage(d, method=method)
    assert ours.shape == theirs.shape == (n - 1, 4)
    np.testing.assert_allclose(ours[:, 2], theirs[:, 2], rtol=1e-9, atol=0)
    np.testing.assert_array_equal(ours[:, 3], theirs[:, 3])
    # Random continuous dissimilarities have no ties, so the merges are the same pairs.
    np.testing.assert_array_equal(np.sort(ours[:, :2], axis=1), np.sort(theirs[:, :2], axis=1))
