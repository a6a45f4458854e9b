"""How a skeleton asset sways, as the wind model's tests and benchmark compare it: each leaf
joint's (a joint no other hangs from) world rotation away from its mean over the clip, read as
UsdSkel composes the `.usda` (tools/skel_poses.py), as a rotation vector (radians, x y z with +Y
up). Compared without joint correspondence: medians over the leaf joints.

    .venv/bin/python tools/wind_measure.py SKELETON.usda [...]

prints each asset's figures as JSON.
"""

import json
import sys

import numpy as np
from pxr import Usd, UsdSkel
from scipy.signal import welch
from scipy.spatial.transform import Rotation

sys.path.insert(0, __import__("pathlib").Path(__file__).resolve().parent.as_posix())
from skel_poses import skel_world  # noqa: E402


def fps_of(usda):
    stage = Usd.Stage.Open(str(usda))
    return stage.GetTimeCodesPerSecond()


def leaf_sway(usda):
    """frames x leaf joints x 3 rotation vectors from each joint's mean world rotation, and the
    frame rate."""
    stage = Usd.Stage.Open(str(usda))
    root = stage.GetDefaultPrim()
    joints = list(UsdSkel.Skeleton(stage.GetPrimAtPath(f"{root.GetPath()}/Skeleton")).GetJointsAttr().Get())
    leaves = [i for i, j in enumerate(joints) if not any(k.startswith(j + "/") for k in joints)]
    rotations, _ = skel_world(usda)
    out = []
    for i in leaves:
        r = Rotation.from_matrix(rotations[:, i])
        out.append((r * r.mean().inv()).as_rotvec())
    return np.stack(out, axis=1), stage.GetTimeCodesPerSecond()


def figures(sway, fps):
    """Medians over the leaf joints: RMS sway angle (radians); mean frequency (Hz, the centroid
    of the sway velocity's power spectrum, Welch's estimate over 4 s windows); the principal
    direction of the sway in the ground plane (degrees from +X towards +Z, modulo 180);
    and each joint's log power spectrum of the velocity for spectral distances. The direction is
    an axis: the joints' own, each weighted alike, averaged as doubled angles."""
    velocity = np.diff(sway, axis=0) * fps
    rms = np.sqrt((sway ** 2).sum(axis=2).mean(axis=0))
    n = min(len(velocity), int(4 * fps))
    f, p = welch(velocity, fs=fps, nperseg=n, axis=0)
    power = p.sum(axis=2)
    centroid = (f[:, None] * power).sum(axis=0) / power.sum(axis=0)
    # The ground-plane sway: the turn about x and z (a turn about z leans along x).
    plane = np.stack([-sway[:, :, 2], sway[:, :, 0]], axis=2)
    # An axis: the joints' principal directions averaged as doubled angles.
    doubled = []
    for j in range(plane.shape[1]):
        c = np.cov(plane[:, j].T)
        w, v = np.linalg.eigh(c)
        doubled.append(np.exp(2j * np.arctan2(v[1, -1], v[0, -1])))
    direction = np.degrees(np.angle(np.mean(doubled)) / 2) % 180
    return {"rms": float(np.median(rms)), "frequency": float(np.median(centroid)),
            "direction": float(direction), "freqs": f, "log_power": np.log(power + 1e-30)}


def autocorrelation_peak(sway, fps, after_s=2.0):
    """The highest autocorrelation of the leaf joints' sway past `after_s` (up to half the clip,
    so every lag averages over at least half its frames)."""
    x = sway.reshape(len(sway), -1)
    x = x - x.mean(axis=0)
    n = len(x)
    spectrum = np.fft.rfft(x, 2 * n, axis=0)
    ac = np.fft.irfft(spectrum * np.conj(spectrum), axis=0)[:n].sum(axis=1)
    # Each lag's mean product over the frames it overlaps, over the variance.
    ac = ac / (n - np.arange(n)) / (ac[0] / n)
    return float(ac[int(after_s * fps):n // 2].max())


def main():
    for usda in sys.argv[1:]:
        sway, fps = leaf_sway(usda)
        fig = figures(sway, fps)
        print(json.dumps({"asset": usda, "rms": fig["rms"], "frequency": fig["frequency"],
                          "direction": fig["direction"], "frames": len(sway), "fps": fps}))


if __name__ == "__main__":
    main()
