"""Shared fixtures of the Python oracle tests: the windcap binary and small outputs of it."""

import json
import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
# The truth helpers (tools/track_truth.py, tools/cluster_truth.py) are modules of tools/.
sys.path.insert(0, str(ROOT / "tools"))
from shared import default_extract_args  # noqa: E402


@pytest.fixture(scope="session")
def windcap():
    exe = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))
    assert pathlib.Path(exe).is_file(), f"build windcap first (cargo build --release): {exe}"

    def run(*args):
        return subprocess.run([exe, *map(str, args)], check=True, capture_output=True, text=True)

    return run


@pytest.fixture(scope="session")
def schema():
    def load(name):
        return json.loads((ROOT / "schemas" / name).read_text())

    return load


@pytest.fixture(scope="session")
def schema_validator(schema):
    """A validator of the schema `name` that resolves references to the other schemas."""
    import jsonschema
    import referencing

    resources = [(f"windcap/{p.name}", referencing.Resource.from_contents(json.loads(p.read_text())))
                 for p in (ROOT / "schemas").glob("*.schema.json")]
    registry = referencing.Registry().with_resources(resources)

    def make(name):
        s = schema(name)
        jsonschema.Draft202012Validator.check_schema(s)
        return jsonschema.Draft202012Validator(s, registry=registry)

    return make


@pytest.fixture(scope="session")
def small_shot(windcap, tmp_path_factory):
    """A small synthetic shot and its masks."""
    out = tmp_path_factory.mktemp("shot")
    windcap("synth", "--out", out / "synth", "--width", 160, "--height", 120, "--frames", 6, "--background-frames", 5)
    windcap("mask", out / "synth" / "frames", "--background", out / "synth" / "background", "--out", out / "mask")
    windcap("track", out / "synth" / "frames", "--background", out / "synth" / "background", "--out", out / "track",
            "--features", 20, "--all-tracks")
    windcap("cluster", out / "track" / "tracks.json", "--out", out / "cluster", "--lod", "2,4")
    windcap("skeleton", out / "track" / "tracks.json", "--hierarchy", out / "cluster" / "hierarchy.json",
            "--out", out / "skeleton")
    return out


@pytest.fixture(scope="session")
def default_synth(windcap, tmp_path_factory):
    """The default synthetic shot (640x480, 150 frames, seed 1)."""
    out = tmp_path_factory.mktemp("default") / "synth"
    windcap("synth", "--out", out)
    return out


@pytest.fixture(scope="session")
def default_extract(windcap, default_synth, tmp_path_factory):
    """`windcap extract` on the default shot, with levels of detail and the studio frame
    numbering; returns the output folder."""
    out = tmp_path_factory.mktemp("extract")
    windcap(*default_extract_args(default_synth, out))
    return out
