"""A skeleton asset's poses as Pixar's UsdSkel composes them, for the tests and benchmarks that
follow windcap's joints: skeleton.json holds no animation (the .usda's SkelAnimation, each level
in its lod variant, is the one copy)."""

import numpy as np
from pxr import Usd, UsdSkel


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

