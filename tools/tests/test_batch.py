"""`windcap batch`: a manifest of three synthetic clips of different plants (seeds, sizes,
a loop, a plant height) runs here and on a throw-away single-node Slurm cluster (as
tools/tests/test_slurm.py starts one) to the same bytes; a failed clip is reported while the
others go on; a re-run redoes only what is missing; and headless Chromium (Debian chromium)
loads the summary page with every contact sheet it shows."""

import json
import os
import pathlib
import shutil
import subprocess
import time

import jsonschema
import pytest

from test_slurm import Cluster

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXE = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))


def windcap(*args, check=True):
    return subprocess.run([EXE, *map(str, args)], check=check, capture_output=True, text=True)


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """Three shots of different plants, a target mesh in three formats, and their manifest."""
    root = tmp_path_factory.mktemp("library")
    for seed, (w, h) in [(1, (320, 240)), (2, (320, 240)), (3, (400, 300))]:
        windcap("synth", "--out", root / f"shot{seed}", "--width", w, "--height", h, "--frames", 60,
                "--background-frames", 10, "--seed", seed)
    windcap("synth-mesh", "--out", root / "mesh", "--triangles", 3000, "--levels", 3)
    render = {"renderer": "povray", "resolution": "96x72", "spp": 1}
    clips = [
        {"name": "shrub1", "clip": "shot1/frames", "background": "shot1/background",
         "meshes": ["mesh/shrub.glb", "mesh/shrub.obj"], "render": {**render, "frames": "1001-1060x10"}},
        {"name": "shrub2", "clip": "shot2/frames", "background": "shot2/background", "loop_frames": 30,
         "meshes": ["mesh/shrub.glb"], "render": {**render, "frames": "1001-1030x10"}},
        {"name": "shrub3", "clip": "shot3/frames", "background": "shot3/background", "plant_height_m": 1.5,
         "meshes": ["mesh/shrub.usda"], "render": {**render, "frames": "1001-1060x20"}},
    ]
    manifest = root / "manifest.json"
    manifest.write_text(json.dumps({"format": "windcap-batch", "version": 1, "clips": clips}, indent=2))
    return manifest


def tree(out):
    """Every file windcap wrote under `out` as {relative path: bytes}: not the renderers' own
    (their logs, and the raw render.exr each leaves in its scene folder, which windcap reads and
    writes again as frame.NNNN.exr), nor the farm's scripts."""
    def windcaps(rel):
        return not ({"logs", "slurm"} & set(rel.parts)) and not ("scenes" in rel.parts and rel.name == "render.exr")

    def content(p):
        # A profile's timings differ run by run: it is compared by being one.
        if p.name == "profile.json":
            return json.loads(p.read_text())["format"].encode()
        return p.read_bytes()
    return {str(p.relative_to(out)): content(p) for p in sorted(out.rglob("*"))
            if p.is_file() and windcaps(p.relative_to(out))}


def test_the_manifest_validates_against_its_schema(library, schema):
    jsonschema.Draft202012Validator(schema("batch.schema.json")).validate(json.loads(library.read_text()))


def test_a_batch_here_and_on_slurm_gives_the_same_bytes(library, schema, tmp_path):
    local, farm = tmp_path / "local", tmp_path / "farm"
    started = time.time()
    windcap("batch", library, "--out", local, "--jobs", 2)
    local_s = time.time() - started
    summary = json.loads((local / "summary.json").read_text())
    jsonschema.Draft202012Validator(schema("batch-summary.schema.json")).validate(summary)
    assert [c["state"] for c in summary["clips"]] == ["done"] * 3
    for c in summary["clips"]:
        assert c["contact_sheet"] and (local / c["contact_sheet"]).is_file()
        assert all((local / p).is_file() for p in c["outputs"]) and c["rig_explains"] > 0.5
    cluster = Cluster(tmp_path / "slurm")
    try:
        cluster.start()
        windcap("batch", library, "--out", farm, "--emit-jobs", "slurm")
        started = time.time()
        lines = cluster.run("bash", farm / "slurm" / "submit.sh").stdout.split("\n")
        ids = {stage: job for stage, job in (line.split() for line in lines if line.strip())}
        assert list(ids) == ["extract", "loop", "bind", "render", "summary"]
        cluster.wait(*ids.values(), seconds=600)
        farm_s = time.time() - started
        states = {stage: sorted({t["JobState"] for t in cluster.job(job)}) for stage, job in ids.items()}
    finally:
        cluster.stop()
    print(f"batch of 3 clips: {local_s:.1f} s here (--jobs 2), {farm_s:.1f} s on the single-node Slurm "
          f"cluster (5 dependent arrays); states {states}")
    assert all(s == ["COMPLETED"] for s in states.values()), states
    ours, theirs = tree(local), tree(farm)
    assert sorted(ours) == sorted(theirs)
    differ = [p for p in ours if ours[p] != theirs[p]]
    assert differ == [], f"{len(differ)} of {len(ours)} files differ, e.g. {differ[:5]}"
    print(f"{len(ours)} files byte-identical")


def without_provenance(path):
    """A file's content less what records the command that wrote it: a JSON file's
    `provenance`, a USD layer's `arguments` and `source` lines; other files as they are."""
    if path.suffix == ".json":
        data = json.loads(path.read_text())
        data.pop("provenance", None)
        return data
    if path.suffix == ".usda":
        return [line for line in path.read_text().splitlines()
                if not line.strip().startswith(("string[] arguments =", "string source ="))]
    return path.read_bytes()


def test_a_batch_makes_what_its_commands_typed_by_hand_make(library, tmp_path):
    """The batch resolves each stage to the options the command of that name takes by default:
    the loop clip's stages typed as commands, into the same layout, write the same files (the
    command line each records aside)."""
    batch = tmp_path / "batch"
    windcap("batch", library, "--out", batch)
    root, hand = library.parent, tmp_path / "hand" / "shrub2"
    windcap("extract", root / "shot2" / "frames", "--background", root / "shot2" / "background",
            "--out", hand / "extract")
    windcap("loop", hand / "extract" / "skeleton.usda", "--length", 30, "--out", hand / "loop" / "loop.usda")
    windcap("bind", "--skeleton", hand / "loop" / "loop.usda", "--mesh", root / "mesh" / "shrub.glb",
            "--out", hand / "bind" / "shrub.usda")
    windcap("render", hand / "bind" / "shrub.usda", "--renderer", "povray", "--frames", "1001-1030x10",
            "--resolution", "96x72", "--spp", 1, "--out", hand / "render")
    names = ["extract/tracks.json", "extract/hierarchy.json", "extract/skeleton.usda", "extract/skeleton.json",
             "extract/report.json", "loop/loop.usda", "loop/loop.json", "bind/shrub.usda",
             "render/frame.1001.exr", "render/frame.1021.exr", "render/contact_sheet.png"]
    differ = [n for n in names if without_provenance(hand / n) != without_provenance(batch / "shrub2" / n)]
    assert differ == [], differ
    print(f"{len(names)} files of the batch's loop clip the same as its commands typed by hand")


def test_a_failed_clip_is_reported_and_a_rerun_redoes_only_what_is_missing(library, tmp_path):
    manifest = json.loads(library.read_text())
    manifest["clips"].append({"name": "broken", "clip": "no-such-shot/frames", "meshes": ["mesh/shrub.glb"]})
    path = library.parent / "manifest_broken.json"
    path.write_text(json.dumps(manifest))
    out = tmp_path / "out"
    run = windcap("batch", path, "--out", out, "--jobs", 2, check=False)
    assert run.returncode == 4, run.stderr
    assert "clip 'broken' failed" in run.stdout + run.stderr and "no-such-shot" in run.stdout + run.stderr
    summary = {c["name"]: c for c in json.loads((out / "summary.json").read_text())["clips"]}
    assert [summary[n]["state"] for n in ["shrub1", "shrub2", "shrub3", "broken"]] == ["done"] * 3 + ["failed"]
    assert "extract" in summary["broken"]["error"] and "no-such-shot" in summary["broken"]["error"]
    # Take away a bound plant and a rendered frame: a re-run makes those again and nothing else.
    (out / "shrub2" / "bind" / "shrub.usda").unlink()
    for ext in ("exr", "png"):
        (out / "shrub1" / "render" / f"frame.1011.{ext}").unlink()
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "logs" not in p.parts}
    time.sleep(0.05)
    windcap("batch", path, "--out", out, "--jobs", 2, check=False)
    remade = sorted(str(p.relative_to(out)) for p in out.rglob("*")
                    if p.is_file() and "logs" not in p.parts and before.get(p) != p.stat().st_mtime_ns)
    print(f"re-run remade {remade}")
    assert "shrub2/bind/shrub.usda" in remade and "shrub1/render/frame.1011.exr" in remade
    untouched = [p for p in remade if p.startswith(("shrub3/", "shrub1/extract/", "shrub2/extract/", "shrub2/loop/"))]
    assert untouched == [], untouched
    assert not any(p.startswith("shrub1/render/frame.") and "1011" not in p for p in remade), remade


def chromium():
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.fail("chromium is not installed: tools/test.sh installs Debian's chromium")
    return found


def test_the_summary_page_loads_every_contact_sheet_in_chromium(library, tmp_path):
    out = tmp_path / "out"
    windcap("batch", library, "--out", out, "--jobs", 2)
    page = out / "summary.html"
    # A page beside it loads it in a frame and reports, once everything has loaded, each image
    # the summary shows and whether it decoded.
    (out / "check.html").write_text("""<!DOCTYPE html><html><body><iframe id="f" src="summary.html"></iframe>
<script>
window.addEventListener("load", () => {
  let lines;
  try {
    const images = [...document.getElementById("f").contentDocument.images];
    lines = images.map(i => i.getAttribute("src") + " " + (i.complete && i.naturalWidth > 0 ? "loaded" : "broken"));
  } catch (e) { lines = ["error " + e]; }
  const out = document.createElement("pre");
  out.id = "re" + "port";
  out.textContent = lines.join("\\n");
  document.body.appendChild(out);
});
</script></body></html>""")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--allow-file-access-from-files",
             "--virtual-time-budget=10000"]
    dom = subprocess.run([chromium(), *flags, "--dump-dom", (out / "check.html").as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    report = dom.split('<pre id="report">')[1].split("</pre>")[0].strip().splitlines()
    print(f"Chromium: {report}")
    summary = json.loads((out / "summary.json").read_text())
    sheets = sorted(c["contact_sheet"] for c in summary["clips"])
    assert sorted(line.split()[0] for line in report) == sheets
    assert all(line.endswith(" loaded") for line in report), report
    shot = tmp_path / "summary.png"
    subprocess.run([chromium(), *flags, "--hide-scrollbars", "--window-size=1280,900", f"--screenshot={shot}",
                    page.as_uri()], capture_output=True, timeout=120, check=True)
    # The screenshot is the page at the window's size, with the contact sheets drawn in it: far
    # more colours than a blank or an error page has.
    import cv2
    import numpy as np
    picture = cv2.imread(str(shot))
    assert picture is not None and picture.shape == (900, 1280, 3)
    colours = len(np.unique(picture.reshape(-1, 3), axis=0))
    assert colours > 1000, colours


@pytest.mark.parametrize("manifest, says", [
    ("{not json", "not a windcap batch manifest"),
    ('{"format": "windcap-batch", "version": 2, "clips": []}', "version 2"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a", "clip": "x"}, {"name": "a", "clip": "y"}]}',
     "clip name 'a' is given twice"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a/b", "clip": "x"}]}', "clip name 'a/b'"),
    ('format = "windcap-batch"\nversion = 1\nclips = 3\n', "not a windcap batch manifest"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a", "clip": "x", "render": {}}]}',
     "a render needs a mesh"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a", "clip": "x", "frames": "ten"}]}',
     "'ten' is not a frame range"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a", "clip": "x", "meshes": ["m.glb"], '
     '"render": {"resolution": "96by72"}}]}', "'96by72' is not an image size"),
    ('{"format": "windcap-batch", "version": 1, "clips": [{"name": "a", "clip": "x", "meshes": ["m.glb"], '
     '"render": {"renderer": "blender"}}]}', "unknown variant `blender`"),
])
def test_a_bad_manifest_is_an_error_naming_it(tmp_path, manifest, says):
    path = tmp_path / ("library.toml" if manifest.startswith("format =") else "library.json")
    path.write_text(manifest)
    run = windcap("batch", path, "--out", tmp_path / "out", check=False)
    assert run.returncode == 3 and str(path) in run.stderr and says in run.stderr, run.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_toml_manifest_is_the_json_one(library, tmp_path):
    """The same clip as TOML (`[[clips]]` tables) and as JSON: the same summary."""
    toml = library.parent / "one.toml"
    toml.write_text('format = "windcap-batch"\nversion = 1\n\n[[clips]]\nname = "shrub3"\nclip = "shot3/frames"\n'
                    'background = "shot3/background"\nplant_height_m = 1.5\nmeshes = ["mesh/shrub.usda"]\n')
    one = library.parent / "one.json"
    one.write_text(json.dumps({"format": "windcap-batch", "version": 1, "clips": [
        {"name": "shrub3", "clip": "shot3/frames", "background": "shot3/background", "plant_height_m": 1.5,
         "meshes": ["mesh/shrub.usda"]}]}))
    for m in (toml, one):
        windcap("batch", m, "--out", tmp_path / m.suffix[1:])
    clips = [json.loads((tmp_path / k / "summary.json").read_text())["clips"] for k in ("toml", "json")]
    assert clips[0] == clips[1] and clips[0][0]["state"] == "done"
