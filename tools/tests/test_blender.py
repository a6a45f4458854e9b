"""Blender (PyPI bpy 5.0, its own Python 3.11 environment) as a real USD and glTF client: it
imports bound plants, the demo's target shrub and a bush Blender itself modelled, and its
evaluated vertices at sway frames must be UsdSkel's to 0.1% of the plant's height, through the
USD importer and through the glTF importer. Opt-in (a large download):
WINDCAP_BLENDER_TESTS=1 tools/test.sh prepares .venv-blender and runs these."""

import os
import pathlib
import subprocess

import numpy as np
import pytest
from pxr import Usd

import gltfcheck
from wholeness_truth import usd_skinned_world

ROOT = pathlib.Path(__file__).resolve().parents[2]
BLENDER = ROOT / ".venv-blender" / "bin" / "python"
SCRIPT = ROOT / "tools" / "blender_skin.py"
# Clip frames (0 is the first) where the default shot sways.
FRAMES = [40, 100]

pytestmark = pytest.mark.skipif(os.environ.get("WINDCAP_BLENDER_TESTS") != "1",
                                reason="Blender is opt-in: WINDCAP_BLENDER_TESTS=1 tools/test.sh")


def blender(*args):
    subprocess.run([str(BLENDER), str(SCRIPT), *map(str, args)], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def plants(windcap, default_extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("blender")
    windcap("synth-mesh", "--out", out / "mesh")
    blender("bush", out / "bush.glb")
    meshes = {"demo shrub": out / "mesh" / "shrub.glb", "Blender's bush": out / "bush.glb"}
    bound = {}
    for k, (name, mesh) in enumerate(meshes.items()):
        folder = out / f"plant{k}"
        windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", mesh,
                "--out", folder / "plant.usda", "--gltf", folder / "plant.glb")
        # The Khronos validator: no error and no warning, Blender's own plant too.
        assert gltfcheck.issues(folder / "plant.glb") == []
        bound[name] = folder
    return bound


@pytest.mark.parametrize("plant", ["demo shrub", "Blender's bush"])
@pytest.mark.parametrize("client", ["usd", "gltf"])
def test_blender_deforms_the_bound_plant_as_usdskel_does(plants, plant, client):
    folder = plants[plant]
    stage = Usd.Stage.Open(str(folder / "plant.usda"))
    start = int(stage.GetStartTimeCode())
    fps = stage.GetTimeCodesPerSecond()
    if client == "usd":
        blender("evaluate", folder / "plant.usda", folder / "usd.npz", ",".join(str(start + f) for f in FRAMES))
        theirs = np.load(folder / "usd.npz")
        key = lambda name, f: f"{name}@{start + f}"  # noqa: E731
    else:
        # glTF keys the clip in seconds from 0; at the clip's rate Blender's frame k is clip frame k.
        blender("evaluate", folder / "plant.glb", folder / "gltf.npz", ",".join(map(str, FRAMES)), "--fps", fps)
        theirs = {k.replace(".", "_"): v for k, v in np.load(folder / "gltf.npz").items()}
        key = lambda name, f: f"{name}@{f}"  # noqa: E731
    worst, height = 0.0, 0.0
    for f in FRAMES:
        points, meshes = usd_skinned_world(stage, f)
        height = max(height, np.ptp(np.vstack(points)[:, 1]))
        names = [m.GetName() for m in meshes]
        at_frame = sorted(k for k in theirs if k.endswith(key("", f)))
        assert sorted(key(n, f) for n in names) == at_frame, f"Blender's meshes at frame {f} are not the plant's"
        for name, p in zip(names, points):
            q = theirs[key(name, f)]
            assert q.shape == p.shape, f"{name}: Blender has {len(q)} vertices, USD {len(p)}"
            worst = max(worst, np.abs(q - p).max())
    print(f"{plant}, Blender's {client} import: largest vertex distance from UsdSkel's {worst:.2e} m, "
          f"{worst / height:.2e} of the plant's height ({height:.3f} m), frames {FRAMES}")
    assert worst <= 1e-3 * height


def exr_alpha(path):
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    return np.array(mi.Bitmap(str(path)))[..., 3]


def iou(a, b):
    """Silhouettes' intersection over union, alpha thresholded at one half."""
    a, b = a > 0.5, b > 0.5
    return (a & b).sum() / (a | b).sum()


@pytest.fixture(scope="module")
def cutout_renders(windcap, default_extract, tmp_path_factory):
    """Blender's alpha-cut bush bound as it is to the default skeleton and rendered at its bind
    pose (the clip's first frame) at 160x120 and 64 samples by Mitsuba and POV-Ray, and by Cycles from windcap's
    camera: the source GLB and windcap's bound USD as Blender imports them."""
    out = tmp_path_factory.mktemp("cutout")
    blender("bush", out / "bush.glb")
    plant = out / "bound" / "plant.usda"
    windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", out / "bush.glb", "--fit", "none",
            "--out", plant)
    frame = int(Usd.Stage.Open(str(plant)).GetStartTimeCode())
    alphas = {}
    for renderer in ["mitsuba", "povray"]:
        windcap("render", plant, "--renderer", renderer, "--mitsuba", ROOT / ".venv" / "bin" / "mitsuba",
                "--frames", f"{frame}-{frame}", "--resolution", "160x120", "--spp", 64, "--out", out / renderer)
        alphas[renderer] = exr_alpha(out / renderer / f"frame.{frame}.exr")
    # windcap's camera, as its Mitsuba scene holds it.
    import xml.etree.ElementTree as ET
    sensor = ET.parse(out / "mitsuba" / "scenes" / str(frame) / "scene.xml").getroot().find("sensor")
    look = sensor.find("transform/lookat")
    vec = lambda k: [float(v) for v in look.get(k).split(",")]  # noqa: E731
    camera = {"origin": vec("origin"), "target": vec("target"), "up": vec("up"), "width": 160, "height": 120,
              "fov": float(sensor.find("float[@name='fov']").get("value"))}
    (out / "camera.json").write_text(__import__("json").dumps(camera))
    for name, asset, at in [("source", out / "bush.glb", 1), ("bound", plant, frame)]:
        blender("render", asset, out / f"cycles_{name}.exr", at, out / "camera.json")
        alphas[f"cycles {name}"] = exr_alpha(out / f"cycles_{name}.exr")
    return alphas


@pytest.mark.parametrize("which", ["mitsuba", "povray", "cycles bound"])
def test_the_cut_out_leaves_render_as_blender_renders_the_source(cutout_renders, which):
    score = iou(cutout_renders[which], cutout_renders["cycles source"])
    coverage = (cutout_renders[which] > 0.5).mean()
    print(f"{which} against Cycles' render of the source GLB: silhouette IoU {score:.3f} "
          f"({coverage:.3f} of the frame covered, the source {(cutout_renders['cycles source'] > 0.5).mean():.3f})")
    assert score >= 0.95
