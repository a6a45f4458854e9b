"""Benchmark: the front end's speed, against references and against another build.

    .venv/bin/python tools/bench_speed.py [--windcap PATH] [--baseline OTHER/windcap]
        [--repeat 5] [--jobs track extract extract-1080p cluster] [--work DIR]

The jobs, on footage made once into --work (default target/bench-speed/) with `windcap synth`
at seeds no test uses (11 for the 640x480 clip of 150 frames with its clean plate, 12 for the
1920x1080 clip of 250 frames):
- `track`: `windcap track` against OpenCV doing the same job (a per-pixel Gaussian background
  model from the clean plate, Shi-Tomasi corners on the plant, pyramidal Lucas-Kanade forward
  and back with windcap's window, levels and thresholds), in a process of its own;
- `extract`, `extract-1080p`: `windcap extract` against ffmpeg decoding the same PNG frames;
- `cluster`: `windcap cluster --distance subspace` with its automatic cut on 2,000 tracks of
  250 frames (8 rigid bodies turning in depth, bench_cluster_speed.py's), against the same cut
  with `--distance rigid`.
Each run is a process of its own; its wall time, and its CPU time (user and system, every
thread) from the system's `wait4`. The runs of one job alternate between windcap, its
reference and --baseline, and the medians are printed with the ratios side by side: windcap to
its reference, and windcap to the baseline (below 1: this build is faster). With --profile
the extract jobs also print where the time went (the run's own profile, the last run's).
"""

import argparse
import json
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

JOBS = ["track", "extract", "extract-1080p", "cluster"]


def counted(args, cwd=None):
    """Runs `args`; its wall seconds, CPU seconds (every thread, children included) and stdout."""
    started = time.monotonic()
    child = subprocess.Popen([str(a) for a in args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, cwd=cwd)
    stdout = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.monotonic() - started
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"failed: {' '.join(map(str, args))}")
    return wall, usage.ru_utime + usage.ru_stime, stdout


def opencv_track(shot, out):
    """The OpenCV pipeline for windcap track's job on `shot`, in this process: written to `out`."""
    import cv2
    from shared import lk_forward_backward

    files = sorted((shot / "frames").glob("*.png"))
    plate = np.stack([cv2.imread(str(p)).astype(np.float32) for p in sorted((shot / "background").glob("*.png"))])
    mean, sigma = plate.mean(0), plate.std(0) + 2.0

    def load(path):
        colour = cv2.imread(str(path))
        plant = (np.abs(colour.astype(np.float32) - mean) / sigma).max(2) > 3.0
        return cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY), plant.astype(np.uint8)

    prev, mask = load(files[0])
    cur = cv2.goodFeaturesToTrack(prev, maxCorners=1600, qualityLevel=0.01, minDistance=5, mask=mask, blockSize=3)
    cur = cur.reshape(-1, 2)
    alive = np.ones(len(cur), bool)
    for path in files[1:]:
        nxt, mask = load(path)
        idx = np.where(alive)[0]
        c = cur[idx]
        to, ok = lk_forward_backward(prev, nxt, c)
        alive[idx[~ok]] = False
        cur[idx] = to
        prev = nxt
    np.save(out, cur[alive])


def make_inputs(exe, work):
    """The clips and tracks the jobs run on, made once."""
    work.mkdir(parents=True, exist_ok=True)
    clips = {"extract": (work / "clip-640", 11, ["--width", 640, "--height", 480, "--frames", 150]),
             "extract-1080p": (work / "clip-1080", 12, ["--width", 1920, "--height", 1080, "--frames", 250])}
    for out, seed, size in clips.values():
        if not (out / "truth.json").is_file():
            subprocess.run([str(a) for a in [exe, "synth", "--out", out, "--seed", seed, *size]], check=True,
                           capture_output=True)
    tracks = work / "tracks-2000x250.json"
    if not tracks.is_file():
        from bench_cluster_speed import bodies
        from bench_hopkins import tracks_json

        xy, _ = bodies(2000, 250)
        tracks.write_text(json.dumps(tracks_json(xy)))
    return {name: path for name, (path, _, _) in clips.items()}, tracks


def job_commands(job, exe, clips, tracks, scratch):
    """For `job`: windcap's arguments (after the program) and the reference's command line (the
    cluster job's is the build under test, `exe`, cutting by the rigid distance)."""
    if job == "track":
        shot = clips["extract"]
        windcap = ["track", shot / "frames", "--background", shot / "background", "--out", scratch / "t"]
        reference = [sys.executable, __file__, "--opencv-track", shot, "--out-npy", scratch / "cv.npy"]
        return windcap, reference, "OpenCV"
    if job in ("extract", "extract-1080p"):
        shot = clips[job]
        windcap = ["extract", shot / "frames", "--background", shot / "background", "--out", scratch / job]
        reference = [shutil.which("ffmpeg"), "-loglevel", "error", "-i", shot / "frames" / "frame.%04d.png",
                     "-f", "null", "-"]
        return windcap, reference, "ffmpeg decoding"
    windcap = ["cluster", tracks, "--distance", "subspace", "--out", scratch / "subspace"]
    reference = [exe, "cluster", tracks, "--distance", "rigid", "--out", scratch / "rigid"]
    return windcap, reference, "rigid"


def run_job(job, builds, clips, tracks, repeat, scratch):
    """Alternates the builds and the reference `repeat` times; the medians, and the last run's
    --json of each build."""
    args, reference, ref_name = job_commands(job, builds[0][1], clips, tracks, scratch)
    walls = {name: [] for name, _ in builds}
    cpus = {name: [] for name, _ in builds}
    ref_wall, ref_cpu, last = [], [], {}
    for _ in range(repeat):
        for name, exe in builds:
            wall, cpu, stdout = counted([exe, *args, "--json"])
            walls[name].append(wall)
            cpus[name].append(cpu)
            last[name] = json.loads(stdout)
        wall, cpu, _ = counted(reference)
        ref_wall.append(wall)
        ref_cpu.append(cpu)
    med = statistics.median
    return ({n: (med(walls[n]), med(cpus[n])) for n in walls}, (med(ref_wall), med(ref_cpu)), ref_name, last)


def print_profile(run):
    p = run["profile"]
    print(f"    where the time went (wall {p['wall_s']:.2f} s, CPU {p['cpu_s']:.2f} s, peak {p['peak_resident_mib']:.0f} MiB "
          "resident):")
    for s in p["stages"]:
        side = " (alongside)" if s["alongside"] else ""
        print(f"      {s['stage']:18s} wall {s['wall_s']:6.2f} s  CPU {s['cpu_s']:6.2f} s{side}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--baseline", help="another build of windcap to alternate with")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--jobs", nargs="+", choices=JOBS, default=JOBS)
    ap.add_argument("--work", type=pathlib.Path, default=ROOT / "target" / "bench-speed")
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--opencv-track", type=pathlib.Path, help=argparse.SUPPRESS)
    ap.add_argument("--out-npy", type=pathlib.Path, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.opencv_track:
        return opencv_track(a.opencv_track, a.out_npy)
    # Each build from a copy of its own, so that rebuilding meanwhile changes nothing here.
    scratch = pathlib.Path(tempfile.mkdtemp(prefix="windcap-speed-"))
    builds = [("windcap", shutil.copy(a.windcap, scratch / "windcap"))]
    if a.baseline:
        builds.append(("baseline", shutil.copy(a.baseline, scratch / "baseline")))
    clips, tracks = make_inputs(builds[0][1], a.work)
    print(f"machine: {os.cpu_count()} cores; median of {a.repeat} alternated runs; wall s (CPU s)")
    header = f"{'job':15s} {'windcap':>15s} {'reference':>15s} {'ratio':>12s}"
    if a.baseline:
        header += f" {'baseline':>15s} {'to baseline':>12s}"
    print(header)
    for job in a.jobs:
        times, (rw, rc), ref_name, last = run_job(job, builds, clips, tracks, a.repeat, scratch)
        w, c = times["windcap"]
        line = f"{job:15s} {w:7.2f} ({c:5.2f}) {rw:7.2f} ({rc:5.2f}) {w / rw:5.2f} ({c / rc:4.2f})"
        if a.baseline:
            bw, bc = times["baseline"]
            line += f" {bw:7.2f} ({bc:5.2f}) {w / bw:5.2f} ({c / bc:4.2f})"
        print(f"{line}   reference: {ref_name}", flush=True)
        if a.profile and job.startswith("extract"):
            print_profile(last["windcap"])
    shutil.rmtree(scratch)


if __name__ == "__main__":
    main()
