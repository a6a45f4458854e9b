"""Welds an ez-tree plant's wood (tools/plants/ez_tree.mjs: a tube per branch, each its own
piece) into one connected manifold mesh, as remeshed, sculpted and scanned plants come: the
union of the branches' tubes as a signed distance field on a voxel grid, its zero level set by
marching cubes (scikit-image). Leaves stay cards of their own. Beside the OBJ, `weld.json`
keeps the truth the bind tests judge by: each stem's axis (the generator's section centres)
and radius, its parent, the stem every wood point came from (the tube its surface is nearest),
and the stem every leaf card grows on.

    .venv/bin/python tools/plants/weld.py EZ_TREE_DIR OUT_DIR [--voxels 320]

Twigs thinner than 1.5 voxels are thickened to that so that they survive the remesh; their
axes are kept as the generator made them.
"""

import argparse
import json
import pathlib
import shutil

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes


def read_obj(path):
    """The OBJ's points and, per object, its triangles (0-based)."""
    points, faces, name = [], {}, None
    for line in pathlib.Path(path).read_text().splitlines():
        if line.startswith("v "):
            points.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("o "):
            name = line.split()[1]
            faces[name] = []
        elif line.startswith("f "):
            faces[name].append([int(v.split("/")[0]) - 1 for v in line.split()[1:]])
    return np.array(points), {k: np.array(v, dtype=np.int64) for k, v in faces.items()}


def stems_of(points, truth):
    """Each branch's axis (its rings' centres) and radius along it."""
    stems = []
    for b in truth["branches"]:
        rings = points[b["first"]:b["first"] + b["count"]].reshape(b["rings"], b["ring"], 3)[:, :-1]
        centre = rings.mean(axis=1)
        radius = np.linalg.norm(rings - centre[:, None], axis=2).mean(axis=1)
        stems.append({"parent": b["parent"], "axis": centre, "radius": radius})
    return stems


def distance_field(stems, lo, voxel, shape, thinnest):
    """The union of the stems' tapered tubes: per grid point, its distance to the nearest tube's
    surface (negative inside)."""
    field = np.full(shape, np.inf, dtype=np.float32)
    for s in stems:
        axis, radius = s["axis"], np.maximum(s["radius"], thinnest)
        for a, b, ra, rb in zip(axis[:-1], axis[1:], radius[:-1], radius[1:]):
            reach = max(ra, rb) + 2 * voxel
            i0 = np.maximum(np.floor((np.minimum(a, b) - reach - lo) / voxel).astype(int), 0)
            i1 = np.minimum(np.ceil((np.maximum(a, b) + reach - lo) / voxel).astype(int) + 1, shape)
            grid = np.stack(np.meshgrid(*[lo[k] + voxel * np.arange(i0[k], i1[k]) for k in range(3)], indexing="ij"),
                            axis=-1)
            ab = b - a
            t = np.clip(((grid - a) @ ab) / max(ab @ ab, 1e-20), 0, 1)
            d = np.linalg.norm(grid - (a + t[..., None] * ab), axis=-1) - (ra + t * (rb - ra))
            box = field[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]]
            np.minimum(box, d.astype(np.float32), out=box)
    return field


def nearest_stem(points, stems, thinnest):
    """The stem whose tube surface each point is nearest."""
    samples, radius, stem = [], [], []
    for k, s in enumerate(stems):
        axis, r = s["axis"], np.maximum(s["radius"], thinnest)
        for a, b, ra, rb in zip(axis[:-1], axis[1:], r[:-1], r[1:]):
            n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * thinnest))))
            t = np.linspace(0, 1, n, endpoint=False)[:, None]
            samples.append(a + t * (b - a))
            radius.append((ra + t[:, 0] * (rb - ra)))
            stem.append(np.full(n, k))
        samples.append(axis[-1:])
        radius.append(r[-1:])
        stem.append([k])
    samples, radius, stem = np.vstack(samples), np.concatenate(radius), np.concatenate(stem)
    d, i = cKDTree(samples).query(points, k=24)
    gap = np.abs(d - radius[i])
    return stem[i[np.arange(len(points)), gap.argmin(axis=1)]]


def weld(source, out, voxels):
    points, faces = read_obj(source / "tree.obj")
    truth = json.loads((source / "truth.json").read_text())
    stems = stems_of(points, truth)
    wood = np.unique(faces["branches"])
    lo, hi = points[wood].min(axis=0), points[wood].max(axis=0)
    height = hi[1] - lo[1]
    voxel = height / voxels
    # A tube thinner than this can fall between the grid's points and break apart.
    thinnest = 1.5 * voxel
    pad = 3 * voxel + max(s["radius"].max() for s in stems)
    lo, hi = lo - pad, hi + pad
    shape = tuple(np.ceil((hi - lo) / voxel).astype(int) + 1)
    field = distance_field(stems, lo, voxel, shape, thinnest)
    field[~np.isfinite(field)] = 4 * voxel
    verts, tris, _, _ = marching_cubes(field, 0.0, spacing=(voxel,) * 3)
    verts = verts + lo
    n = len(verts)
    a, b = tris.ravel(), np.roll(tris, -1, axis=1).ravel()
    count, label = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(n, n)), directed=False)
    if count != 1:
        # Slivers marching cubes leaves apart from the wood (a voxel's worth): not the plant's.
        sizes = np.bincount(label)
        print(f"weld: {count - 1} slivers of {np.sort(sizes)[:-1].tolist()} points left out")
        keep_label = sizes.argmax()
        keep = label == keep_label
        remap = np.cumsum(keep) - 1
        tris = remap[tris[keep[tris].all(axis=1)]]
        verts = verts[keep]
    wood_stem = nearest_stem(verts, stems, thinnest)
    leaf_points = np.unique(faces["leaves"])
    leaf_remap = np.full(len(points), -1)
    leaf_remap[leaf_points] = len(verts) + np.arange(len(leaf_points))
    out.mkdir(parents=True, exist_ok=True)
    for f in ("tree.mtl", "bark.jpg", "leaf.png"):
        shutil.copy(source / f, out / f)
    lines = ["# ez-tree plant welded into one piece by tools/plants/weld.py", "mtllib tree.mtl", "o wood", "usemtl bark"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points[leaf_points]]
    lines += [f"f {i + 1} {j + 1} {k + 1}" for i, j, k in tris]
    lines += ["o leaves", "usemtl leaf"]
    lines += ["f " + " ".join(str(leaf_remap[v] + 1) for v in f) for f in faces["leaves"]]
    (out / "tree.obj").write_text("\n".join(lines) + "\n")
    record = {
        "height": float(height),
        "stems": [{"parent": s["parent"], "axis": s["axis"].round(6).tolist(), "radius": s["radius"].round(6).tolist()}
                  for s in stems],
        "wood_points": len(verts),
        "wood_faces": len(tris),
        "wood_stem": wood_stem.tolist(),
        "leaves": [{"first": int(leaf_remap[lf["first"]]), "count": lf["count"], "stem": lf["branch"]}
                   for lf in truth["leaves"]],
    }
    (out / "weld.json").write_text(json.dumps(record))
    return record


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("source", type=pathlib.Path)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--voxels", type=int, default=320, help="voxels across the plant's height")
    args = ap.parse_args()
    r = weld(args.source, args.out, args.voxels)
    print(f"welded {len(r['stems'])} stems into one piece of {r['wood_points']} points, {len(r['leaves'])} leaves "
          f"-> {args.out / 'tree.obj'}")


if __name__ == "__main__":
    main()
