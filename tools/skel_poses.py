"""A skeleton asset's poses as Pixar's UsdSkel composes them, for the tests and benchmarks that
follow windcap's joints: skeleton.json holds the default level's animation no more (the .usda's
SkelAnimation is the one copy), and a level of detail's as local transforms only."""

import numpy as np
from pxr import Usd, UsdSkel
from scipy.spatial.transform import Rotation


def skel_world(usda, frames=None):
    """Every joint's skeleton-space transform at each of the asset's first `frames` frames (all
    by default), as UsdSkel composes the .usda's animation: rotations (frames x joints x 3 x 3,
    rotating column vectors) and positions (frames x joints x 3, scene units)."""
    stage = Usd.Stage.Open(str(usda))
    root = stage.GetDefaultPrim()
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton")))
    start, end = int(stage.GetStartTimeCode()), int(stage.GetEndTimeCode())
    count = end - start + 1 if frames is None else frames
    # Gf's matrices act on row vectors: the rotation is the transpose of the upper block.
    m = np.array([np.array(query.ComputeJointSkelTransforms(Usd.TimeCode(start + t))) for t in range(count)])
    return np.swapaxes(m[:, :, :3, :3], -1, -2), m[:, :, 3, :3]


def compose(joints, animation):
    """A level of detail's animation from skeleton.json (per frame, each joint's local transform
    as [tx, ty, tz, w, x, y, z]) composed down its joints: rotations and positions as
    `skel_world` gives them."""
    frames, n = len(animation), len(joints)
    rotations, positions = np.zeros((frames, n, 3, 3)), np.zeros((frames, n, 3))
    for f, pose in enumerate(animation):
        for j, (joint, trs) in enumerate(zip(joints, pose)):
            tx, ty, tz, w, x, y, z = trs
            r, t = Rotation.from_quat([x, y, z, w]).as_matrix(), np.array([tx, ty, tz])
            p = joint["parent"]
            if p < 0:
                rotations[f, j], positions[f, j] = r, t
            else:
                rotations[f, j] = rotations[f, p] @ r
                positions[f, j] = rotations[f, p] @ t + positions[f, p]
    return rotations, positions
