"""Benchmark: windcap's front end on photoreal shots with exact truth (tools/photoreal.py),
plants windcap did not model, rendered by Blender Cycles.

    .venv/bin/python tools/bench_photoreal.py [--windcap PATH] [--cache DIR] [--only NAME ...]
        [--render-only] [--extract "OPTIONS"] [--tag SUFFIX]
    .venv/bin/python tools/bench_photoreal.py --small tests/data/photoreal/bush-small (or oak-small)
    .venv/bin/python tools/bench_photoreal.py --ladder [--only NAME ...] [--kept-only]

Each shot of SWEEP is rendered once into the cache (default target/photoreal/, keyed by its
parameters and tools/photoreal.py's VERSION), H.264 and smaller shots are made from a
rendered one by ffmpeg. Then `windcap extract` runs on it with its defaults, no plate, and the
figures are printed per shot and over the sweep (see `score`):
- tracking error of the rigged features against the exact point, median / p90 (pixels, in
  frames where the point is in view), and OpenCV's plain pyramidal LK from the same start
  points, frame to frame;
- the points' own motion from their start, median / p90;
- the rigged features on the plant, and on scenery (soil, stones, wall, trees, shadows);
- the skeleton's base against the trunk's foot (pixels);
- the automatic cut's ARI against the true branches (the trunk's children's subtrees) and
  the best cut's; the replica's share of the non-rigid motion; the capture report's grade.

With `--ladder`, each shot's ladder instead (tools/ladder.py: the rig with one more stage's
input replaced by the truth at each rung), on the sweep's shots and on the kept ones
(tests/data/photoreal/*; `--kept-only` for those alone, which need no Blender).

Blender (PyPI bpy 5.0) runs from .venv-blender; ez-tree (tools/plants) makes the plants.
"""

import argparse
import hashlib
import json
import pathlib
import subprocess
import sys

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from cluster_truth import cut_agreement  # noqa: E402
from photoreal_truth import SCENERY, Shot  # noqa: E402
from shared import ez_tree  # noqa: E402

# The sweep: plants, wind, light, distance, resolution, codec. `from` shots are made from a
# rendered one: `codec` re-encodes it, `scale` resizes it.
SWEEP = {
    "bush-moderate": {"plant": ("Bush 1", 7), "args": {"wind": 1.0, "seed": 1}},
    "bush-strong-toward": {"plant": ("Bush 1", 7), "args": {"wind": 2.5, "toward-camera": 1.0, "seed": 2}},
    "oak-low-sun": {"plant": ("Oak Medium", 7),
                    "args": {"wind": 1.0, "seed": 3, "height-m": 2.4, "distance": 5.5, "sun-elevation": 25}},
    "bush-strong-toward-h264": {"from": "bush-strong-toward", "codec": "h264"},
    "bush-moderate-320": {"from": "bush-moderate", "scale": 2 / 3},
}
FRAMES = 72
# The shots the tests keep (tests/data/photoreal/NAME): small and quick, JPEG frames, a share of
# the leaves. The bush in strong wind; the oak, whose bare trunk shows, in a moderate one.
SMALL = {
    "bush-small": {"plant": ("Bush 1", 7), "args": {"wind": 3.0, "seed": 5, "frames": 24, "width": 240, "height": 180,
                                                   "samples": 8, "leaf-share": 0.4, "format": "jpeg"}},
    "oak-small": {"plant": ("Oak Medium", 7), "args": {"wind": 1.0, "seed": 6, "frames": 24, "width": 240,
                                                      "height": 180, "samples": 8, "leaf-share": 0.3,
                                                      "format": "jpeg", "height-m": 2.4, "distance": 5.5,
                                                      "sun-elevation": 25}},
}


def plant_dir(cache, preset, seed):
    out = cache / "plants" / f"{preset.replace(' ', '_')}-{seed}"
    if not (out / "truth.json").is_file():
        ez_tree(preset, seed, out)
    return out


def key(spec):
    version = next(line for line in (HERE / "photoreal.py").read_text().splitlines() if line.startswith("VERSION = "))
    h = hashlib.sha256(version.encode())
    h.update(json.dumps(spec, sort_keys=True).encode())
    h.update(str(FRAMES).encode())
    return h.hexdigest()[:12]


def render_small(cache, out):
    """Renders the tests' shot named as `out`'s folder (a key of SMALL) into `out`, recording the
    plant's ez-tree preset and seed."""
    spec = SMALL[out.name]
    plant = plant_dir(cache, *spec["plant"])
    cmd = [str(ROOT / ".venv-blender" / "bin" / "python"), str(HERE / "photoreal.py"), str(plant), str(out)]
    for k, v in spec["args"].items():
        cmd += [f"--{k}", str(v)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    meta = json.loads((out / "truth.json").read_text())
    meta["ez_tree"] = [spec["plant"][0], str(spec["plant"][1])]
    meta["parameters"]["plant"] = "PLANT"
    meta["parameters"]["out"] = "OUT"
    meta["command"] = "tools/bench_photoreal.py --small " + "tests/data/photoreal/" + out.name
    (out / "truth.json").write_text(json.dumps(meta, indent=1) + "\n")


def render(cache, name, log=sys.stderr):
    """The shot's folder, rendered (or derived) when the cache lacks it."""
    spec = SWEEP[name]
    out = cache / f"{name}-{key(spec)}"
    if (out / "done").is_file():
        return out
    if "from" in spec:
        source = render(cache, spec["from"], log)
        (out / "frames").mkdir(parents=True, exist_ok=True)
        for f in ("truth.npz", "truth.json"):
            (out / f).unlink(missing_ok=True)
            (out / f).symlink_to(source / f)
        if not (out / "ids").exists():
            (out / "ids").symlink_to(source / "ids")
        if spec.get("codec") == "h264":
            subprocess.run(["ffmpeg", "-y", "-loglevel", "error", "-framerate", "24", "-i",
                            str(source / "frames" / "frame.%04d.png"), "-c:v", "libx264", "-crf", "23",
                            "-pix_fmt", "yuv420p", str(out / "clip.mp4")], check=True)
        if "scale" in spec:
            for p in sorted((source / "frames").glob("frame.*.png")):
                im = cv2.imread(str(p))
                size = (round(im.shape[1] * spec["scale"]), round(im.shape[0] * spec["scale"]))
                cv2.imwrite(str(out / "frames" / p.name), cv2.resize(im, size, interpolation=cv2.INTER_AREA))
        (out / "done").write_text(json.dumps(spec) + "\n")
        return out
    plant = plant_dir(cache, *spec["plant"])
    cmd = [str(ROOT / ".venv-blender" / "bin" / "python"), str(HERE / "photoreal.py"), str(plant), str(out),
           "--frames", str(FRAMES)]
    for k, v in spec["args"].items():
        cmd += [f"--{k}", str(v)]
    print(f"bench_photoreal: rendering {name} ({' '.join(cmd[2:])})", file=log, flush=True)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    (out / "done").write_text(json.dumps(spec) + "\n")
    return out


def footage(shot):
    clip = shot / "clip.mp4"
    return clip if clip.is_file() else shot / "frames"


def opencv_lk(frames_dir_or_clip, starts, first_frames, count):
    """OpenCV's plain pyramidal LK (21 px window, 3 levels), frame to frame, from each start
    point at its first frame (NaN before it and once lost)."""
    if frames_dir_or_clip.suffix == ".mp4":
        cap = cv2.VideoCapture(str(frames_dir_or_clip))
        grey = []
        while True:
            ok, im = cap.read()
            if not ok:
                break
            grey.append(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY))
    else:
        grey = [cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in sorted(frames_dir_or_clip.glob("frame.*"))]
    grey = grey[:count]
    out = np.full((len(grey), len(starts), 2), np.nan)
    for j, (p, f0) in enumerate(zip(starts, first_frames)):
        out[f0, j] = p
    alive = np.zeros(len(starts), bool)
    for f in range(len(grey) - 1):
        alive |= np.array(first_frames) == f
        idx = np.nonzero(alive & np.isfinite(out[f, :, 0]))[0]
        if len(idx) == 0:
            continue
        nxt, status, _ = cv2.calcOpticalFlowPyrLK(grey[f], grey[f + 1], out[f, idx].astype(np.float32).reshape(-1, 1, 2),
                                                  None, winSize=(21, 21), maxLevel=3)
        good = status.ravel() == 1
        out[f + 1, idx[good]] = nxt.reshape(-1, 2)[good]
    return out


def score(shot_dir, work, scale=1.0):
    """The figures of `windcap extract`'s output in `work` against the shot's truth."""
    shot = Shot(shot_dir, scale)
    load = lambda name: json.loads((work / name).read_text())  # noqa: E731
    tracks, hierarchy, report = load("tracks.json"), load("hierarchy.json"), load("report.json")
    skeleton = load("skeleton.json")
    by_id = {f["id"]: f for f in tracks["features"]}
    used = [by_id[i] for i in hierarchy["features"]]
    n_frames = min(tracks["frames"], shot.frames)
    pos = np.full((n_frames, len(used), 2), np.nan)
    first = []
    for j, f in enumerate(used):
        for t, p in enumerate(f["positions"][:n_frames]):
            if p is not None:
                pos[t, j] = p
        first.append(int(np.argmax(np.isfinite(pos[:, j, 0]))))
    objects = np.zeros(len(used), np.int64)
    local = np.zeros((len(used), 3))
    for f0 in sorted(set(first)):
        sel = np.array(first) == f0
        o, l = shot.cast(f0, pos[f0, sel])
        objects[sel], local[sel] = o, l
    truth = shot.follow(objects, local)[:n_frames]
    visible = shot.in_view(objects, truth)[:n_frames]
    role = shot.role[objects]
    on_plant = (role > 0) & (role < SCENERY)
    err = np.linalg.norm(pos - truth, axis=2)
    mask = visible & np.isfinite(err) & on_plant[None, :]
    for j, f0 in enumerate(first):
        mask[: f0 + 1, j] = False
    e = err[mask]
    lk = opencv_lk(footage(shot_dir), [pos[f0, j] for j, f0 in enumerate(first)], first, n_frames)
    lk_err = np.linalg.norm(lk - truth, axis=2)
    lk_mask = visible & np.isfinite(lk_err) & on_plant[None, :]
    for j, f0 in enumerate(first):
        lk_mask[: f0 + 1, j] = False
    motion = np.linalg.norm(truth - truth[np.array(first), np.arange(len(used))][None], axis=2)[mask]
    labels = shot.top_branch(objects)
    on = labels >= 0
    cut_ari, best = cut_agreement(labels, hierarchy)
    base_true = shot.pixels(shot.base[None], 0)[0]
    base_px = np.array(skeleton["base_px"], np.float64)
    # The mask against the id pass's plant pixels, every sixth frame.
    masks = sorted((work / "mask" / "masks").glob("*.png"))
    iou, off = [], []
    for f in range(0, min(len(masks), n_frames), 6):
        m = cv2.imread(str(masks[f]), cv2.IMREAD_GRAYSCALE) > 127
        ids = shot.ids(f)
        if scale != 1.0:
            ids = cv2.resize(ids.astype(np.float32), m.shape[::-1], interpolation=cv2.INTER_NEAREST).astype(np.int64)
        plant = (shot.role[ids] > 0) & (shot.role[ids] < SCENERY)
        iou.append((m & plant).sum() / max((m | plant).sum(), 1))
        off.append((m & ~plant).sum() / max(m.sum(), 1))
    return {
        "mask_iou": float(np.mean(iou)) if iou else None, "mask_off_plant": float(np.mean(off)) if off else None,
        "features": len(used),
        "track_median": float(np.median(e)), "track_p90": float(np.percentile(e, 90)),
        "lk_median": float(np.median(lk_err[lk_mask])), "lk_p90": float(np.percentile(lk_err[lk_mask], 90)),
        "motion_median": float(np.median(motion)), "motion_p90": float(np.percentile(motion, 90)),
        "on_plant": float(on_plant.mean()), "on_scenery": float((role == SCENERY).mean()),
        "base_px": float(np.linalg.norm(base_px - base_true)),
        "groups": int(hierarchy["cuts"][0]["groups"]) if hierarchy["cuts"] else 0,
        "true_groups": int(len(set(labels[on]))),
        "cut_ari": cut_ari, "best_ari": best,
        "replica": report["fidelity"]["rig"]["beyond_one_similarity"],
        "grade": report.get("grade"),
    }


def window_floor(shot_dir, work, half, features=120):
    """What a perfect window tracker would err by (`ladder.window_motion`) against each rigged
    feature's centre point's own motion, in frames 1 on (median, p90, pixels)."""
    from ladder import window_motion
    shot = Shot(shot_dir)
    tracks = json.loads((work / "tracks.json").read_text())
    by_id = {f["id"]: f for f in tracks["features"]}
    used = [by_id[i] for i in json.loads((work / "hierarchy.json").read_text())["features"]]
    p0 = np.array([f["positions"][0] for f in used if f["positions"][0] is not None][:features])
    centre = shot.follow(*shot.cast(0, p0))
    e = np.linalg.norm(window_motion(shot, 0, p0, half) - centre, axis=2)[1:]
    return float(np.nanmedian(e)), float(np.nanpercentile(e, 90))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--windcap", default=str(ROOT / "target" / "release" / "windcap"))
    ap.add_argument("--cache", type=pathlib.Path, default=ROOT / "target" / "photoreal")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--render-only", action="store_true")
    ap.add_argument("--floor", action="store_true", help="also what a perfect 21 and 7 px window tracker would err by")
    ap.add_argument("--small", type=pathlib.Path, help="render the tests' small shot into this folder, and stop")
    ap.add_argument("--extract", default="", help="more options for windcap extract, one string")
    ap.add_argument("--tag", default="", help="a suffix for the runs' folders")
    ap.add_argument("--ladder", action="store_true", help="each shot's ladder (tools/ladder.py)")
    ap.add_argument("--kept-only", action="store_true", help="with --ladder: the kept shots alone")
    args = ap.parse_args()
    if args.small:
        render_small(args.cache, args.small)
        return
    if args.ladder:
        run_ladder(args)
        return
    names = args.only or list(SWEEP)
    shots = {n: render(args.cache, n) for n in names}
    if args.render_only:
        return
    rows = {}
    for name, shot in shots.items():
        work = args.cache / "runs" / (name + args.tag)
        subprocess.run([args.windcap, "extract", str(footage(shot)), "--out", str(work), *args.extract.split()],
                       check=True, capture_output=True, text=True)
        subprocess.run([args.windcap, "mask", str(footage(shot)), "--out", str(work / "mask")], check=True,
                       capture_output=True, text=True)
        rows[name] = score(shot, work, SWEEP[name].get("scale", 1.0))
        if args.floor and "scale" not in SWEEP[name]:
            for half in (10, 3):
                rows[name][f"floor_{2 * half + 1}"] = window_floor(shot, work, half)
        print(name, json.dumps(rows[name]), flush=True)
    print(table(rows))


def run_ladder(args):
    """Prints the ladder of every shot asked for, the kept shots after the sweep's."""
    import shutil

    from ladder import ladder, table as ladder_table
    shots = {}
    names = [] if args.kept_only else (args.only or list(SWEEP))
    kept = sorted((ROOT / "tests" / "data" / "photoreal").iterdir())
    jobs = [(n, render(args.cache, n), SWEEP[n].get("scale", 1.0)) for n in names]
    jobs += [(p.name, p, 1.0) for p in kept if not args.only or p.name in args.only]
    for name, shot, scale in jobs:
        work = args.cache / "ladder" / (name + args.tag)
        # Every rung runs again but windcap's extract, kept when it ran with this build.
        done = work / "windcap" / "report.json"
        if work.exists() and (not done.is_file() or done.stat().st_mtime < pathlib.Path(args.windcap).stat().st_mtime):
            shutil.rmtree(work)
        shots[name] = ladder(args.windcap, shot, footage(shot), work, scale)
        print(name, json.dumps(shots[name]), flush=True)
    print(ladder_table(shots))


def table(rows):
    """The figures as a Markdown table, a column per shot."""
    f = lambda v, d=2: "-" if v is None else f"{v:.{d}f}"  # noqa: E731
    pct = lambda v: "-" if v is None else f"{100 * v:.0f}%"  # noqa: E731
    lines = ["| | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    spec = [
        ("tracking error, median / p90 (px)", lambda r: f"{f(r['track_median'])} / {f(r['track_p90'])}"),
        ("OpenCV LK from the same points, median / p90", lambda r: f"{f(r['lk_median'])} / {f(r['lk_p90'])}"),
        ("a perfect 21 px window tracker; 7 px", lambda r: " ; ".join(
            f"{f(r[k][0])} / {f(r[k][1])}" if k in r else "-" for k in ("floor_21", "floor_7"))),
        ("the points' own motion, median / p90", lambda r: f"{f(r['motion_median'])} / {f(r['motion_p90'])}"),
        ("rigged features on the plant; on scenery", lambda r: f"{pct(r['on_plant'])}; {pct(r['on_scenery'])}"),
        ("mask IoU against the plant; mask off the plant", lambda r: f"{f(r['mask_iou'])}; {pct(r['mask_off_plant'])}"),
        ("base against the trunk's foot (px)", lambda r: f(r["base_px"], 1)),
        ("automatic cut ARI (groups / true); best cut", lambda r: f"{f(r['cut_ari'])} ({r['groups']} / {r['true_groups']}); {f(r['best_ari'])}"),
        ("replica, of the non-rigid motion", lambda r: pct(r["replica"])),
        ("grade", lambda r: r["grade"]),
    ]
    for label, cell in spec:
        lines.append(f"| {label} | " + " | ".join(cell(r) for r in rows.values()) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
