"""`--json` on every subcommand: standard output is exactly one JSON object valid against
schemas/run.schema.json, every output it names exists, and errors come as objects too."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXE = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))


@pytest.fixture(scope="module")
def check(schema_validator):
    v = schema_validator("run.schema.json")
    seen = set()

    def run(*args, code=0):
        out = subprocess.run([EXE, *map(str, args), "--json"], capture_output=True, text=True)
        assert out.returncode == code, out.stderr
        lines = out.stdout.splitlines()
        assert len(lines) == 1, f"standard output is not one line: {out.stdout!r}"
        run = json.loads(lines[0])
        v.validate(run)
        if code == 0:
            assert run["status"] == "ok" and run["error"] is None
            missing = [p for p in run["outputs"] if not pathlib.Path(p).exists()]
            assert run["outputs"] and not missing, f"{args[0]}: outputs not written: {missing}"
            seen.add(run["command"])
        else:
            assert run["error"]["exit_code"] == code
        return run

    run.seen = seen
    return run


def test_every_subcommand_reports_its_run_as_json(check, small_shot, default_extract, tmp_path):
    shot = small_shot / "synth"
    t = tmp_path
    check("synth", "--out", t / "s", "--width", 96, "--height", 72, "--frames", 4, "--background-frames", 3)
    mask = check("mask", shot / "frames", "--background", shot / "background", "--out", t / "m")
    assert mask["counts"]["frames"] == 6
    # The studio convention by default: masks, USD time codes and renders all start at 1001.
    assert json.loads((t / "m" / "mask.json").read_text())["time_codes"] == list(range(1001, 1007))
    assert (t / "m" / "masks" / "frame.1001.png").is_file() and (t / "m" / "masked" / "frame.1006.png").is_file()
    tracks = check("track", shot / "frames", "--background", shot / "background", "--out", t / "t",
                   "--features", 20, "--all-tracks")
    written = json.loads((t / "t" / "tracks.json").read_text())
    assert tracks["outputs"] == [str(t / "t" / "tracks.json")]
    assert tracks["counts"]["features"] == len(written["features"]) >= 10
    check("cluster", t / "t" / "tracks.json", "--out", t / "c", "--groups", 3)
    skeleton = check("skeleton", t / "t" / "tracks.json", "--hierarchy", t / "c" / "hierarchy.json",
                     "--out", t / "k")
    assert skeleton["counts"]["groups"] == 3
    from pxr import Usd
    stage = Usd.Stage.Open(str(t / "k" / "skeleton.usda"))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1001, 1006)
    extract = check("extract", shot / "frames", "--background", shot / "background", "--out", t / "x",
                    "--features", 20, "--all-tracks")
    assert set(extract["counts"]) == {"track", "cluster", "skeleton"}
    check("synth-mesh", "--out", t / "mesh", "--triangles", 2000, "--levels", 2)
    bind = check("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", t / "mesh" / "shrub.glb",
                 "--out", t / "b" / "plant.usda", "--gltf", t / "b" / "plant.glb")
    assert bind["counts"]["meshes"] == 2 and bind["counts"]["retarget"] == "structure"
    assert sorted(bind["outputs"]) == sorted(str(t / "b" / n) for n in [
        "plant.usda", "plant_skeleton.usda", "plant_skeleton.json", "plant_retarget.png", "plant.glb"])
    assert set(bind["counts"]["wholeness"]) == {"separation_p99", "stretch_p99", "leaf_stretch_p99", "stalk_p99",
                                                "foot", "motion_p95", "branches_moving"}
    check("loop", default_extract / "skeleton.usda", "--length", 40, "--out", t / "l" / "loop.usda")
    check("retime", t / "l" / "loop.usda", "--strength", 1.5, "--out", t / "l" / "gusty.usda")
    wind = check("wind", default_extract / "skeleton.usda", "--seconds", 8, "--out", t / "w" / "gale.usda")
    assert sorted(wind["outputs"]) == sorted(str(t / "w" / n) for n in ["gale.usda", "gale.json", "gale_wind.json",
                                                                                     "gale_wind.png"])
    assert wind["counts"]["frames"] == 200 and wind["counts"]["fitted"] is True
    check("bind", "--skeleton", t / "l" / "loop.usda", "--mesh", t / "mesh" / "shrub.glb",
          "--out", t / "l" / "plant_loop.usda")
    scatter = check("scatter", t / "l" / "plant_loop.usda", "--count", 4, "--area", "2x2",
                    "--out", t / "p" / "patch.usda")
    assert scatter["counts"]["plants"] == 4
    check("bind", "--skeleton", t / "k" / "skeleton.usda", "--mesh", t / "mesh" / "shrub.glb",
          "--out", t / "small" / "plant.usda")
    render = check("render", t / "small" / "plant.usda", "--frames", "1001-1002", "--resolution", "48x36",
                   "--spp", 1, "--renderer", "povray", "--out", t / "r")
    assert render["counts"]["rendered"] == 2 and render["failed_frames"] == []
    assert (t / "r" / "frame.1001.exr").is_file() and (t / "r" / "frame.1002.png").is_file()
    check("demo", "--out", t / "demo", "--frames", 6)
    manifest = t / "library.json"
    manifest.write_text(json.dumps({"format": "windcap-batch", "version": 1, "clips": [
        {"name": "a", "clip": str(shot / "frames"), "background": str(shot / "background"),
         "meshes": [str(t / "mesh" / "shrub.glb")]}]}))
    batch = check("batch", manifest, "--out", t / "batch")
    assert batch["counts"] == {"clips": 1, "failed": 0}
    assert check.seen == {"synth", "mask", "track", "cluster", "skeleton", "extract", "synth-mesh", "bind", "loop",
                          "retime", "wind", "scatter", "render", "demo", "batch"}


def test_errors_are_json_objects_with_their_exit_code(check, tmp_path):
    missing = check("bind", "--skeleton", tmp_path / "none.usda", "--mesh", tmp_path / "none.glb",
                    "--out", tmp_path / "p.usda", code=3)
    assert missing["status"] == "error" and "none.usda" in missing["error"]["message"]
    usage = check("render", "plant.usda", "--resolution", "96x", code=2)
    assert "--resolution" in usage["error"]["message"]
