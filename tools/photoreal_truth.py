"""Exact truth for a photoreal shot (tools/photoreal.py): where any pixel's point of the scene
goes, frame by frame, and whether it is in view.

A feature's point is what the pinhole ray through its pixel hits first at its start frame: every
triangle of the scene (each object's own, moved by its world matrix at that frame) is tested
(Moller-Trumbore), a leaf's where its texture's alpha keeps it (bilinear, at one half, as the
render cuts it). The hit's object carries the point rigidly: at frame t it is that object's
matrix at t applied to the point in the object's own space, projected by the camera. It is in
view where the id pass (`ids/`) shows its object within a pixel of where it projects.

    python tools/photoreal_truth.py SHOT    # checks the truth against the id pass
"""

import pathlib
import sys

import cv2
import numpy as np

SKY, BRANCH, LEAF, SCENERY = 0, 1, 2, 3


class Shot:
    def __init__(self, path, scale=1.0):
        """The shot at `path`; `scale` < 1 for its frames resized by that factor (pixel
        centres at whole coordinates in both)."""
        self.path = pathlib.Path(path)
        t = np.load(self.path / "truth.npz")
        self.tri_local = t["tri_local"].astype(np.float64)
        self.tri_uv = t["tri_uv"].astype(np.float64)
        self.tri_object = t["tri_object"]
        self.tri_cutout = t["tri_cutout"]
        self.alpha = t["alpha"].astype(np.float64) / 255.0
        self.matrices = t["matrices"].astype(np.float64)
        self.projection = t["projection"]
        self.role = t["role"]
        self.branch = t["branch"]
        self.parent = t["parent"]
        self.base = t["base"]
        self.frames = self.matrices.shape[0]
        self.scale = scale
        self._ids = {}

    def pixels(self, world, frame):
        """World points (n x 3) to pixels at `frame` (n x 2)."""
        h = self.projection[frame] @ np.c_[world, np.ones(len(world))].T
        uv = (h[:2] / h[2]).T
        return (uv + 0.5) * self.scale - 0.5

    def ids(self, frame):
        if frame not in self._ids:
            im = cv2.imread(str(self.path / "ids" / f"id.{frame:04d}.png"), cv2.IMREAD_UNCHANGED)
            self._ids[frame] = im[:, :, 2].astype(np.int32) + 256 * im[:, :, 1].astype(np.int32)
        return self._ids[frame]

    def world_triangles(self, frame):
        m = self.matrices[frame, self.tri_object]
        return np.einsum("tij,tkj->tki", m[:, :3, :3], self.tri_local) + m[:, None, :3, 3]

    def _alpha_at(self, uv):
        h, w = self.alpha.shape
        x = np.clip(uv[:, 0] * w - 0.5, 0, w - 1)
        y = np.clip((1.0 - uv[:, 1]) * h - 0.5, 0, h - 1)
        x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
        x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
        fx, fy = x - x0, y - y0
        a = self.alpha
        return ((a[y0, x0] * (1 - fx) + a[y0, x1] * fx) * (1 - fy) + (a[y1, x0] * (1 - fx) + a[y1, x1] * fx) * fy)

    def cast(self, frame, pixels):
        """What the pinhole rays through `pixels` (n x 2, this shot's scale) hit at `frame`:
        per ray the object (0: the sky) and the point in the object's own space."""
        pixels = (np.asarray(pixels, np.float64) + 0.5) / self.scale - 0.5
        p = self.projection[frame]
        m_inv = np.linalg.inv(p[:, :3])
        centre = -m_inv @ p[:, 3]
        dirs = (m_inv @ np.c_[pixels, np.ones(len(pixels))].T).T
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        tri = self.world_triangles(frame)
        v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        s = centre - v0
        q = np.cross(s, e1)
        objects = np.zeros(len(pixels), np.int64)
        local = np.zeros((len(pixels), 3))
        for i, d in enumerate(dirs):
            pv = np.cross(d, e2)
            det = np.einsum("ij,ij->i", e1, pv)
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                u = np.einsum("ij,ij->i", s, pv) * inv
                v = (q @ d) * inv
                t = np.einsum("ij,ij->i", e2, q) * inv
            hit = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
            idx = np.nonzero(hit)[0]
            if len(idx) == 0:
                continue
            idx = idx[np.argsort(t[idx])]
            cut = self.tri_cutout[idx]
            if cut.any():
                bu, bv = u[idx], v[idx]
                uv = self.tri_uv[idx, 0] * (1 - bu - bv)[:, None] + self.tri_uv[idx, 1] * bu[:, None] + self.tri_uv[idx, 2] * bv[:, None]
                kept = ~cut | (self._alpha_at(uv) > 0.5)
                idx = idx[kept]
                if len(idx) == 0:
                    continue
            first = idx[0]
            obj = self.tri_object[first]
            world = centre + t[first] * d
            mat = self.matrices[frame, obj]
            objects[i] = obj
            local[i] = np.linalg.solve(mat[:3, :3], world - mat[:3, 3])
        return objects, local

    def follow(self, objects, local):
        """The pixels (frames x n x 2) of points held by `objects` at `local` (NaN on the sky)."""
        out = np.full((self.frames, len(objects), 2), np.nan)
        held = objects > 0
        for f in range(self.frames):
            m = self.matrices[f, objects[held]]
            world = np.einsum("nij,nj->ni", m[:, :3, :3], local[held]) + m[:, :3, 3]
            out[f, held] = self.pixels(world, f)
        return out

    def in_view(self, objects, positions):
        """Per frame and point, whether the id pass shows the point's object within a pixel of
        where it projects (frames x n)."""
        out = np.zeros(positions.shape[:2], bool)
        for f in range(self.frames):
            ids = self.ids(f)
            h, w = ids.shape
            full = (positions[f] + 0.5) / self.scale - 0.5
            for j, (x, y) in enumerate(full):
                if objects[j] <= 0 or not np.isfinite(x):
                    continue
                xi, yi = int(round(x)), int(round(y))
                patch = ids[max(yi - 1, 0):yi + 2, max(xi - 1, 0):xi + 2]
                out[f, j] = patch.size > 0 and bool((patch == objects[j]).any())
        return out

    def top_branch(self, objects):
        """Per object, the trunk's child its branch descends from (the trunk itself: 0; -1 for
        scenery and sky): the true groups of the plant's motion."""
        out = np.full(len(objects), -1)
        for j, o in enumerate(objects):
            b = self.branch[o] if o > 0 else -1
            if b < 0:
                continue
            while self.parent[b] > 0:
                b = self.parent[b]
            out[j] = b
        return out


def check(path):
    """The share of sampled pixels where the ray-cast object is the id pass's, at frame 0 and
    at the last frame (followed from frame 0)."""
    shot = Shot(path)
    ids = shot.ids(0)
    h, w = ids.shape
    rng = np.random.default_rng(0)
    px = np.c_[rng.integers(0, w, 400), rng.integers(0, h, 400)].astype(np.float64)
    objects, local = shot.cast(0, px)
    seen = ids[px[:, 1].astype(int), px[:, 0].astype(int)]
    agree0 = float(np.mean(objects == seen))
    plant = shot.role[objects] < SCENERY
    pos = shot.follow(objects, local)
    visible = shot.in_view(objects, pos)
    return {"agree_frame0": agree0, "plant_points": int(plant.sum()),
            "plant_in_view_last": float(visible[-1, plant & (objects > 0)].mean())}


if __name__ == "__main__":
    print(check(sys.argv[1]))
