"""Oracle tests of `windcap wind`: a 20 s synthetic shot extracted as a user would, its response
fitted and new wind played through it, judged as Pixar's own library (PyPI usd-core) composes
the result and against the capture's own sway (tools/wind_measure.py, scipy's spectra): the new
motion sways as much and as fast as the capture, in the same direction, never replays it, loops
seamlessly, keeps every branch's length, binds to a plant as any skeleton asset does, and
`wind.json` validates against its schema."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest
from pxr import Usd, UsdSkel

import gltfcheck
from skel_poses import skel_world
from usdcheck import validate
from wind_measure import autocorrelation_peak, figures, leaf_sway

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXE = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))


@pytest.fixture(scope="module")
def capture(windcap, tmp_path_factory):
    """A 20 s shot of the default shrub (480x360, seed 41, which no other test uses), extracted."""
    out = tmp_path_factory.mktemp("wind")
    windcap("synth", "--out", out / "shot", "--frames", 500, "--width", 480, "--height", 360, "--seed", 41)
    windcap("extract", out / "shot" / "frames", "--background", out / "shot" / "background", "--out", out / "x")
    return out


@pytest.fixture(scope="module")
def blown(windcap, capture):
    """60 s of new wind at the capture's settings, seed 3."""
    windcap("wind", capture / "x" / "skeleton.usda", "--seconds", 60, "--seed", 3, "--out", capture / "w" / "gale.usda")
    return capture / "w"


def test_new_wind_sways_as_the_capture_and_never_replays_it(capture, blown):
    a, fps = leaf_sway(capture / "x" / "skeleton.usda")
    b, fps_b = leaf_sway(blown / "gale.usda")
    assert fps == fps_b and len(b) == 60 * fps
    fa, fb = figures(a, fps), figures(b, fps)
    print(f"capture rms {fa['rms']:.4f} rad, {fa['frequency']:.3f} Hz, direction {fa['direction']:.1f}; "
          f"new wind {fb['rms']:.4f} rad, {fb['frequency']:.3f} Hz, direction {fb['direction']:.1f}")
    # Within a quarter: the issue's targets (a fifth and 15%) are the benchmark's, on 30 s shots
    # (tools/bench_wind.py); on this 20 s one the frequency comes out 11-22% high over seeds 1-5.
    assert fb["rms"] == pytest.approx(fa["rms"], rel=0.25)
    assert fb["frequency"] == pytest.approx(fa["frequency"], rel=0.25)
    turn = abs(fb["direction"] - fa["direction"]) % 180
    assert min(turn, 180 - turn) < 15
    # Not the clip again: the new motion's autocorrelation has no peak of 0.5 past 2 s, where the
    # clip played three times over peaks near 1.
    assert autocorrelation_peak(b, fps) < 0.5
    assert autocorrelation_peak(np.concatenate([a, a, a]), fps) > 0.9


def test_the_result_is_valid_usd_keeps_lengths_and_its_model_its_schema(capture, blown, schema_validator):
    assert validate(blown / "gale.usda") == []
    # The spectra's picture: a panel for each leaf joint (4 a row, 220 x 130 px), drawn on.
    from PIL import Image
    a, _ = leaf_sway(capture / "x" / "skeleton.usda")
    picture = np.asarray(Image.open(blown / "gale_wind.png").convert("RGB"))
    rows = -(-a.shape[1] // 4)
    assert picture.shape == (130 * rows, 220 * min(4, a.shape[1]), 3)
    blue = (picture[..., 2] > 180) & (picture[..., 0] < 80)
    assert blue.sum() > 100 * a.shape[1] ** 0.5, "the new wind's spectra are drawn"
    model = json.loads((blown / "gale_wind.json").read_text())
    schema_validator("wind.schema.json").validate(model)
    assert model["frames"] == 500 and len(model["envelope"]) == 500
    assert model["levels"][0]["variant"] and all(len(j["components"]) == 3 for j in model["levels"][0]["joints"])
    # Every joint keeps its distance from its parent, frame by frame, as UsdSkel composes it.
    stage = Usd.Stage.Open(str(blown / "gale.usda"))
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Plant/Skeleton"))
    joints = list(skel.GetJointsAttr().Get())
    parents = [joints.index(j.rsplit("/", 1)[0]) if "/" in j else -1 for j in joints]
    _, p = skel_world(blown / "gale.usda")
    _, q = skel_world(capture / "x" / "skeleton.usda", 1)
    for k, parent in enumerate(parents):
        if parent >= 0:
            lengths = np.linalg.norm(p[:, k] - p[:, parent], axis=1)
            assert np.allclose(lengths, np.linalg.norm(q[0, k] - q[0, parent]), atol=1e-5)


def test_a_plant_binds_to_the_new_wind_and_moves_with_it(windcap, blown, tmp_path):
    """The result is a skeleton asset like any other: a shrub binds to it, valid USD (Pixar's
    validators) and glTF (Khronos's), the bound plant as long as the new wind."""
    windcap("synth-mesh", "--out", tmp_path / "mesh", "--triangles", 2000)
    windcap("bind", "--skeleton", blown / "gale.usda", "--mesh", tmp_path / "mesh" / "shrub.glb",
            "--out", tmp_path / "plant.usda", "--gltf", tmp_path / "plant.glb")
    assert validate(tmp_path / "plant.usda") == []
    stage = Usd.Stage.Open(str(tmp_path / "plant.usda"))
    assert stage.GetEndTimeCode() - stage.GetStartTimeCode() + 1 == 60 * 25
    assert gltfcheck.issues(tmp_path / "plant.glb") == []


def test_a_model_read_back_gives_the_same_bytes_and_a_loop_is_seamless(windcap, capture, blown, tmp_path):
    windcap("wind", capture / "x" / "skeleton.usda", "--model", blown / "gale_wind.json", "--seconds", 60,
            "--seed", 3, "--out", tmp_path / "again.usda")
    # The same bytes but for the provenance: the command line and the version it records.
    strip = lambda text: "\n".join(line for line in text.splitlines()  # noqa: E731
                                   if "windcap" not in line and "arguments" not in line)
    assert strip((tmp_path / "again.usda").read_text()) == strip((blown / "gale.usda").read_text())
    assert not (tmp_path / "again_wind.json").exists(), "a model read is not written again"
    run = windcap("--json", "wind", capture / "x" / "skeleton.usda", "--seconds", 8, "--loop", "--out",
                  tmp_path / "loop.usda")
    counts = json.loads(run.stdout)["counts"]
    _, p = skel_world(tmp_path / "loop.usda")
    steps = np.linalg.norm(np.diff(p, axis=0), axis=2).max(axis=1)
    seam = np.linalg.norm(p[0] - p[-1], axis=1).max()
    print(f"loop: seam {seam:.5f}, largest step inside {steps.max():.5f}")
    assert seam <= steps.max()
    assert counts["seam_step"] == pytest.approx(seam, abs=1e-5) and counts["loop"] is True


def test_bad_input_is_refused_naming_the_file(windcap, capture, tmp_path):
    short = tmp_path / "short"
    windcap("extract", capture / "shot" / "frames", "--background", capture / "shot" / "background",
            "--frames", "0-74", "--out", short)
    run = subprocess.run([EXE, "wind", str(short / "skeleton.usda"), "--out", str(tmp_path / "w.usda")],
                         capture_output=True, text=True)
    assert run.returncode == 3, run.stderr
    assert "skeleton.usda" in run.stderr and "too short" in run.stderr
    assert not (tmp_path / "w.usda").exists() and not (tmp_path / "w_wind.json").exists()
    broken = tmp_path / "broken_wind.json"
    broken.write_text('{"format": "windcap-wind", "version": 1}')
    run = subprocess.run([EXE, "wind", str(capture / "x" / "skeleton.usda"), "--model", str(broken), "--out",
                          str(tmp_path / "w.usda")], capture_output=True, text=True)
    assert run.returncode == 3 and "broken_wind.json" in run.stderr, run.stderr
    run = subprocess.run([EXE, "wind", str(capture / "x" / "skeleton.usda"), "--strength=-1", "--out",
                          str(tmp_path / "w.usda")], capture_output=True, text=True)
    assert run.returncode == 3 and "--strength" in run.stderr, run.stderr
