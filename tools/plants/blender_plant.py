"""Makes a plant in Blender (bpy) whose wood is one welded manifold mesh, as Blender users model
them: a branching curve skeleton of curved stems grown from a seed, skinned by Blender's Skin
modifier (which welds every stem into its parent where they join) and smoothed by its
Subdivision Surface modifier; leaves are cards near (not on) the twigs. Beside the OBJ,
`weld.json` keeps the truth the bind tests judge by, in tools/plants/weld.py's form: each
stem's axis (the skeleton's vertices, its first on its parent's axis) and radius, its parent,
the stem every wood point belongs to (the tube its surface is nearest) and the stem every leaf
card grows on.

    .venv-blender/bin/python tools/plants/blender_plant.py OUT_DIR [--preset sapling|shrub] [--seed N]

The kept plants of the tests are in tests/data/blender-plant/, each made by the command in its
`made.json`.
"""

import argparse
import json
import pathlib

import bpy
import numpy as np

# Per preset: the height, the trunk's share of it, how many stems grow from a stem at each
# order (the last order carries the leaves), their length as a share of their parent's, the
# angle they leave it at (degrees), how much a stem wanders per segment, how strongly it turns
# upward, the trunk's radius as a share of the height, and the leaves' length.
PRESETS = {
    "sapling": {"height": 2.5, "trunk": 1.0, "children": [5, 3], "length": [0.45, 0.5], "angle": (35, 60),
                "wander": 0.10, "upward": 0.04, "radius": 0.018, "leaf": 0.05},
    "shrub": {"height": 1.2, "trunk": 0.12, "children": [5, 3, 2], "length": [5.5, 0.45, 0.5], "angle": (20, 55),
              "wander": 0.12, "upward": 0.05, "radius": 0.03, "leaf": 0.06},
}
# Segments of a stem as long as the height; the fewest a stem gets.
SEGMENTS = 20
FEWEST = 4


def unit(v):
    return v / np.linalg.norm(v)


def grow(rng, p, stems, base, direction, length, radius, order, parent):
    """Grows one stem and, recursively, the stems on it; appends them to `stems`."""
    n = max(FEWEST, int(round(SEGMENTS * length / p["height"])))
    axis, d = [np.asarray(base, dtype=float)], unit(direction)
    for _ in range(n):
        d = unit(d + p["wander"] * rng.normal(size=3) + p["upward"] * np.array([0.0, 1.0, 0.0]))
        axis.append(axis[-1] + d * length / n)
    axis = np.array(axis)
    radii = radius * (1.0 - 0.7 * np.linspace(0.0, 1.0, n + 1))
    stems.append({"parent": parent, "axis": axis, "radius": radii, "order": order})
    me = len(stems) - 1
    if order >= len(p["children"]):
        return
    # Children from distinct vertices of the stem's outer three quarters (the trunk's: above
    # its lowest fifth), spread round it.
    first = max(1, n // 5 if parent is None else n // 4)
    count = min(p["children"][order], n - first)
    slots = np.sort(rng.choice(np.arange(first, n), size=count, replace=False))
    spin = rng.uniform(0, 2 * np.pi)
    for k, j in enumerate(slots):
        along = unit(axis[min(j + 1, n)] - axis[j - 1])
        side = unit(np.cross(along, [np.cos(spin + 2.4 * k), 0.3, np.sin(spin + 2.4 * k)]))
        tilt = np.radians(rng.uniform(*p["angle"]))
        t = j / n
        share = p["length"][order] * (1.0 - 0.5 * t if parent is not None or p["trunk"] == 1.0 else 1.0)
        grow(rng, p, stems, axis[j], np.cos(tilt) * along + np.sin(tilt) * side, length * share,
             max(0.55 * radii[j], 0.0015 * p["height"]), order + 1, me)


def skeleton(preset, seed):
    p = PRESETS[preset]
    rng = np.random.default_rng(seed)
    stems = []
    h = p["height"]
    grow(rng, p, stems, [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], p["trunk"] * h * (0.75 if p["trunk"] == 1.0 else 1.0),
         p["radius"] * h, 0, None)
    return p, stems, rng


def number_vertices(stems):
    """Numbers the skeleton's vertices: the trunk's, then each stem's own after its parent's,
    its first being the parent's vertex it grows from (`vertex_ids`)."""
    count = 0
    for s in stems:
        if s["parent"] is None:
            s["vertex_ids"] = list(range(len(s["axis"])))
        else:
            parent = stems[s["parent"]]
            j = int(np.argmin(np.linalg.norm(parent["axis"] - s["axis"][0], axis=1)))
            s["vertex_ids"] = [parent["vertex_ids"][j]] + list(range(count, count + len(s["axis"]) - 1))
        count = s["vertex_ids"][-1] + 1


def skinned_wood(stems):
    """The stems' skeleton as one Blender mesh, skinned and subdivided: the evaluated mesh's
    points and triangles."""
    number_vertices(stems)
    verts, radii, edges = [], [], []
    for s in stems:
        own = slice(0, None) if s["parent"] is None else slice(1, None)
        verts += [tuple(a) for a in s["axis"][own]]
        radii += list(s["radius"][own])
        edges += list(zip(s["vertex_ids"][:-1], s["vertex_ids"][1:]))
    mesh = bpy.data.meshes.new("wood")
    mesh.from_pydata(verts, edges, [])
    obj = bpy.data.objects.new("wood", mesh)
    bpy.context.scene.collection.objects.link(obj)
    skin = obj.modifiers.new("skin", "SKIN")
    skin.branch_smoothing = 0.5
    for i, r in enumerate(radii):
        mesh.skin_vertices[0].data[i].radius = (r, r)
    mesh.skin_vertices[0].data[0].use_root = True
    obj.modifiers.new("subdivision", "SUBSURF").levels = 1
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    evaluated.calc_loop_triangles()
    points = np.array([v.co[:] for v in evaluated.vertices])
    tris = np.array([t.vertices[:] for t in evaluated.loop_triangles], dtype=np.int64)
    # The Skin modifier leaves a stray point where stems meet at a vertex now and then.
    used = np.zeros(len(points), dtype=bool)
    used[tris.ravel()] = True
    remap = np.cumsum(used) - 1
    return points[used], remap[tris]


def connected(n, tris):
    """Whether the triangles join all `n` points into one piece."""
    parent = np.arange(n)

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in tris:
        for x, y in ((a, b), (b, c)):
            rx, ry = root(x), root(y)
            if rx != ry:
                parent[rx] = ry
    return len({root(i) for i in range(n)}) == 1


def nearest_stem(points, stems):
    """The stem whose tapered tube surface each point is nearest."""
    a = np.vstack([s["axis"][:-1] for s in stems])
    b = np.vstack([s["axis"][1:] for s in stems])
    ra = np.concatenate([s["radius"][:-1] for s in stems])
    rb = np.concatenate([s["radius"][1:] for s in stems])
    stem = np.concatenate([np.full(len(s["axis"]) - 1, k) for k, s in enumerate(stems)])
    ab = b - a
    out = np.empty(len(points), dtype=np.int64)
    for start in range(0, len(points), 512):
        q = points[start:start + 512, None, :]
        t = np.clip(np.einsum("psk,sk->ps", q - a, ab) / np.einsum("sk,sk->s", ab, ab), 0.0, 1.0)
        d = np.linalg.norm(q - (a + t[..., None] * ab), axis=2) - (ra + t * (rb - ra))
        out[start:start + 512] = stem[np.abs(d).argmin(axis=1)]
    return out


def leaf_cards(rng, p, stems):
    """Cards on the last order's stems, three per axis vertex past the second, and on the outer
    half of the order before, one per vertex; each grows from the middle of its base edge a
    little off the twig's surface: its four corners and stem."""
    last = max(s["order"] for s in stems)
    size = p["leaf"] * p["height"]
    cards = []
    for k, s in enumerate(stems):
        n = len(s["axis"])
        at = {last: np.repeat(np.arange(2, n), 3), last - 1: np.arange(n // 2, n)}.get(s["order"], [])
        for i in at:
            along = unit(s["axis"][i] - s["axis"][i - 1])
            out = unit(np.cross(along, rng.normal(size=3)))
            stalk = s["axis"][i] + (1.6 * s["radius"][i] + 0.002 * p["height"]) * out
            grows = unit(out + 0.6 * along + 0.3 * np.array([0.0, 1.0, 0.0]))
            across = unit(np.cross(grows, along))
            length = size * rng.uniform(0.7, 1.2)
            half = 0.25 * length * across
            cards.append(([stalk - half, stalk + half, stalk + half + length * grows, stalk - half + length * grows], k))
    return cards


def make(out, preset, seed):
    p, stems, rng = skeleton(preset, seed)
    points, tris = skinned_wood(stems)
    if not connected(len(points), tris):
        raise SystemExit(f"blender_plant: {preset} {seed}: the skinned wood is not one piece")
    wood_stem = nearest_stem(points, stems)
    cards = leaf_cards(rng, p, stems)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tree.mtl").write_text("newmtl bark\nKd 0.35 0.25 0.16\nnewmtl leaf\nKd 0.22 0.5 0.16\n")
    n = len(points)
    lines = ["# a plant made in Blender by tools/plants/blender_plant.py", "mtllib tree.mtl", "o wood", "usemtl bark"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in points]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for corners, _ in cards for x, y, z in corners]
    lines += [f"f {i + 1} {j + 1} {k + 1}" for i, j, k in tris]
    lines += ["o leaves", "usemtl leaf"]
    for c in range(len(cards)):
        a = n + 4 * c + 1
        lines += [f"f {a} {a + 1} {a + 2}", f"f {a} {a + 2} {a + 3}"]
    (out / "tree.obj").write_text("\n".join(lines) + "\n")
    record = {
        "height": float(np.ptp(points[:, 1])),
        "stems": [{"parent": s["parent"], "axis": s["axis"].round(6).tolist(), "radius": s["radius"].round(6).tolist()}
                  for s in stems],
        "wood_points": n,
        "wood_faces": len(tris),
        "wood_stem": wood_stem.tolist(),
        "leaves": [{"first": n + 4 * c, "count": 4, "stem": k} for c, (_, k) in enumerate(cards)],
    }
    (out / "weld.json").write_text(json.dumps(record))
    (out / "made.json").write_text(json.dumps({
        "command": f".venv-blender/bin/python tools/plants/blender_plant.py OUT --preset {preset} --seed {seed}",
        "blender": bpy.app.version_string, "preset": preset, "seed": seed}, indent=1) + "\n")
    print(f"blender_plant: {preset} {seed}: {len(stems)} stems, {n} wood points, {len(cards)} leaves -> {out}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=pathlib.Path)
    ap.add_argument("--preset", choices=sorted(PRESETS), default="sapling")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    make(a.out, a.preset, a.seed)


if __name__ == "__main__":
    main()
