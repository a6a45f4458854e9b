"""How well a rig's motion in depth matches a synthetic shot's true branches.

Under windcap's orthographic camera, depth is seen only through foreshortening and parallax, so
the rig's motion towards and away from the camera is the part of it worth checking against the
truth. Each tip joint of `skeleton.json` stands for its group, which stands for the true
terminal branch most of its features lie on (`cluster_truth.true_branches`); its depth at every
frame, less its depth at the first, is compared with that branch end's (`truth.json`,
`positions_3d` along the camera's axis), both in pixels. The camera cannot tell a motion in
depth from its mirror image, so the comparison takes the sign, over the whole shot, that agrees
better. Used by tools/bench_rig.py; also a command:

    python tools/rig_truth.py SHOT_DIR EXTRACT_DIR
"""

import json
import pathlib
import sys

import numpy as np

from cluster_truth import true_branches
from skel_poses import skel_world


def largest_tilt(rotations):
    """How far any joint turns out of the image plane from its first frame's orientation (the
    angle its turn takes the view axis through), degrees, at most; `rotations` as
    `skel_poses.skel_world` gives them."""
    relative = np.einsum("tjab,jcb->tjac", rotations, rotations[0])
    # The view axis turned: the third column. Its angle from the axis by arctan2, which stays
    # exact near 0 where arccos of its third entry would not.
    view = relative[:, :, :, 2]
    return float(np.degrees(np.arctan2(np.hypot(view[..., 0], view[..., 1]), view[..., 2])).max())


def depth_agreement(shot, extract):
    """The tips' motion in depth against their true branches': `explained`, the share of the
    true motion's sum of squares that the rig's explains (1 - residual / truth, under the better
    sign; 0 for a rig that stays in the plane, below 0 where it moves in depth where the plant
    does not), `correlation` (Pearson, under the same sign), and the root mean square of both
    (`rig_px`, `true_px`); and the rig's `largest_tilt` (degrees)."""
    shot, extract = pathlib.Path(shot), pathlib.Path(extract)
    load = lambda p: json.loads(p.read_text())  # noqa: E731
    skeleton, truth = load(extract / "skeleton.json"), load(shot / "truth.json")
    tracks, hierarchy = load(extract / "tracks.json"), load(extract / "hierarchy.json")
    branch = true_branches(shot, tracks, hierarchy)
    labels = np.array(hierarchy["terminal_labels"])
    camera = np.array(truth["camera"]["image_from_world"])
    toward = -np.cross(camera[0, :3], camera[1, :3])
    toward /= np.linalg.norm(toward)
    rotations, positions = skel_world(extract / "skeleton.usda", skeleton["frames"])
    world = positions / skeleton["scene_units_per_pixel"]
    rig, true = [], []
    for j, joint in enumerate(skeleton["joints"]):
        if joint["kind"] != "tip":
            continue
        on = branch[(labels == joint["terminal_label"]) & (branch >= 0)]
        if len(on) == 0:
            continue
        end = np.array(truth["joints"][np.bincount(on).argmax()]["positions_3d"]) @ toward
        end *= truth["camera"]["pixels_per_meter"]
        rig.append(world[:, j, 2] - world[0, j, 2])
        true.append(end - end[0])
    rig, true = np.array(rig).ravel(), np.array(true).ravel()
    sign = 1.0 if ((rig - true) ** 2).sum() <= ((rig + true) ** 2).sum() else -1.0
    moved = rig.std() > 0 and true.std() > 0
    return {
        "explained": float(1 - ((sign * rig - true) ** 2).sum() / (true ** 2).sum()),
        "correlation": float(np.corrcoef(sign * rig, true)[0, 1]) if moved else 0.0,
        "rig_px": float(np.sqrt((rig ** 2).mean())),
        "true_px": float(np.sqrt((true ** 2).mean())),
        "largest_tilt": largest_tilt(rotations),
    }


if __name__ == "__main__":
    print(json.dumps(depth_agreement(*sys.argv[1:3]), indent=2))
