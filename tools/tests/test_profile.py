"""Where a run's time goes (`--json`'s profile, extract's profile.json) against what the
operating system counted for the same process, as GNU time reports it: its wall time, its CPU
time and its resident peak."""

import json
import os
import pathlib
import subprocess

from shared import default_extract_args

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXE = os.environ.get("WINDCAP", str(ROOT / "target" / "release" / "windcap"))


def run_counted(args, tmp_path):
    """Runs windcap with `args` under GNU time; its run object, and the wall seconds, CPU
    seconds and peak resident MiB the system counted for it. (time forks windcap from a small
    process: a child forked from this one would count this interpreter's memory as its own.)"""
    counts = tmp_path / "time.txt"
    out = subprocess.run(["/usr/bin/time", "-f", "%e %U %S %M", "-o", str(counts), EXE, *map(str, args), "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    wall, user, system, kb = counts.read_text().split()[-4:]
    return json.loads(out.stdout), float(wall), float(user) + float(system), int(kb) / 1024


def test_extract_profile_accounts_for_its_run_as_the_system_counts_it(schema_validator, default_synth, tmp_path):
    out = tmp_path / "x"
    run, wall, cpu, resident = run_counted(default_extract_args(default_synth, out), tmp_path)
    schema_validator("run.schema.json").validate(run)
    p = run["profile"]
    stages = {s["stage"]: s for s in p["stages"]}
    expected = {"open", "background model", "decode", "mask", "pyramid", "detect", "track", "refine", "camera",
                "select", "cluster", "skeleton", "report", "write"}
    assert expected <= set(stages), sorted(stages)
    assert {s["stage"] for s in p["stages"] if s["alongside"]} == {"decode", "mask", "pyramid"}
    # The run's figures are the process's: a little less than the system's, which include
    # starting and ending the process and printing the summary (time's to 10 ms).
    assert 0.9 * wall - 0.1 <= p["wall_s"] <= wall + 0.01
    assert 0.9 * cpu - 0.1 <= p["cpu_s"] <= cpu + 0.03
    assert 0.95 * resident <= p["peak_resident_mib"] <= resident + 0.5
    # Every second of the main thread is some stage's, and no CPU second is counted twice.
    main_wall = sum(s["wall_s"] for s in p["stages"] if not s["alongside"])
    assert 0.95 * p["wall_s"] - 0.05 <= main_wall <= p["wall_s"]
    all_cpu = sum(s["cpu_s"] for s in p["stages"])
    assert 0.95 * p["cpu_s"] - 0.05 <= all_cpu <= 1.01 * p["cpu_s"] + 0.05
    # Decoding 150 PNG frames takes time; each stage's peak is within the run's.
    assert stages["decode"]["cpu_s"] > 0.05
    assert all(s["peak_heap_mib"] <= p["peak_heap_mib"] for s in p["stages"] if not s["alongside"])
    # profile.json holds the same stages, written just before the run ended.
    written = json.loads((out / "profile.json").read_text())
    schema_validator("profile.schema.json").validate(written)
    assert written["format"] == "windcap-profile"
    assert [s["stage"] for s in written["profile"]["stages"]] == [s["stage"] for s in p["stages"]]
    assert written["profile"]["wall_s"] <= p["wall_s"]


def test_bind_profile_names_its_stages(schema_validator, default_extract, tmp_path):
    subprocess.run([EXE, "synth-mesh", "--out", str(tmp_path / "mesh"), "--triangles", "4000"], check=True,
                   capture_output=True)
    for retarget, middle in [("structure", "retarget"), ("capture", "weights")]:
        run, wall, _, _ = run_counted(["bind", "--skeleton", default_extract / "skeleton.usda", "--mesh",
                                       tmp_path / "mesh" / "shrub.obj", "--retarget", retarget,
                                       "--out", tmp_path / retarget / "plant.usda"], tmp_path)
        schema_validator("run.schema.json").validate(run)
        names = [s["stage"] for s in run["profile"]["stages"]]
        assert names[0] == "read" and middle in names and "measure" in names and "write" in names, names
        # time gives its wall seconds to 10 ms.
        assert ("graph" in names) and sum(s["wall_s"] for s in run["profile"]["stages"]) <= wall + 0.01
