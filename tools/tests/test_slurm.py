"""The farm for real: a throw-away single-node Slurm cluster (Debian slurmctld, slurmd and munge,
which tools/test.sh installs) started on localhost under a temporary folder, with its own munge
key, slurm.conf, spool and state folders, and no system service touched; everything is stopped
at the end. windcap's emitted scripts are submitted with sbatch and waited for with squeue and
scontrol. A cluster that cannot start fails the test with its logs, rather than skipping it."""

import os
import pathlib
import shutil
import signal
import socket
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def program(name):
    found = shutil.which(name) or next((p for p in (f"/usr/sbin/{name}", f"/usr/bin/{name}")
                                        if os.access(p, os.X_OK)), None)
    if found is None:
        pytest.fail(f"{name} is not installed: tools/test.sh installs slurmctld, slurmd, slurm-client and munge")
    return found


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """slurmctld, slurmd and munged of one temporary folder; `run` runs a Slurm client on it."""

    def __init__(self, root):
        self.root = root
        self.env = dict(os.environ, SLURM_CONF=str(root / "slurm.conf"))
        self.daemons = []

    def start(self):
        r = self.root
        for d in ("munge", "state", "spool"):
            (r / d).mkdir(parents=True)
        (r / "munge").chmod(0o700)
        key = r / "munge" / "munge.key"
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
        socket_path = r / "munge" / "munge.socket.2"
        self.daemons.append(subprocess.Popen(
            [program("munged"), "-F", "-f", f"--socket={socket_path}", f"--key-file={key}",
             f"--pid-file={r / 'munge' / 'munged.pid'}", f"--log-file={r / 'munge' / 'munged.log'}",
             f"--seed-file={r / 'munge' / 'seed'}"], stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT))
        self.wait_for(socket_path.exists, "munged's socket", r / "munge" / "munged.log")
        cpus = max(2, os.cpu_count() or 2)
        (r / "slurm.conf").write_text(f"""ClusterName=windcap
SlurmctldHost=localhost
SlurmUser={os.environ.get("USER", "root") if os.getuid() else "root"}
AuthType=auth/munge
AuthInfo=socket={socket_path}
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SlurmctldPidFile={r / "slurmctld.pid"}
SlurmctldPort={free_port()}
SlurmdPidFile={r / "slurmd.pid"}
SlurmdPort={free_port()}
SlurmdSpoolDir={r / "spool"}
StateSaveLocation={r / "state"}
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SlurmctldLogFile={r / "slurmctld.log"}
SlurmdLogFile={r / "slurmd.log"}
MinJobAge=3600
NodeName=localhost NodeHostname={socket.gethostname()} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN
PartitionName=windcap Nodes=localhost Default=YES MaxTime=INFINITE State=UP
""")
        conf = str(r / "slurm.conf")
        self.daemons.append(subprocess.Popen([program("slurmctld"), "-D", "-f", conf],
                                             stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=self.env))
        self.wait_for(lambda: self.run("sinfo", check=False).returncode == 0, "slurmctld", r / "slurmctld.log")
        self.daemons.append(subprocess.Popen([program("slurmd"), "-D", "-f", conf, "-N", "localhost"],
                                             stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=self.env))
        idle = lambda: "idle" in self.run("sinfo", "-h", "-o", "%T", check=False).stdout  # noqa: E731
        self.wait_for(idle, "slurmd (the node idle)", r / "slurmd.log")

    def wait_for(self, ready, what, log, seconds=30):
        end = time.time() + seconds
        while time.time() < end:
            if ready():
                return
            if any(d.poll() is not None for d in self.daemons):
                break
            time.sleep(0.2)
        text = log.read_text()[-3000:] if log.exists() else "(no log)"
        pytest.fail(f"cannot start the single-node Slurm cluster: {what} did not come up; {log}:\n{text}")

    def run(self, *args, check=True):
        return subprocess.run([program(args[0]), *map(str, args[1:])], env=self.env, check=check,
                              capture_output=True, text=True)

    def job(self, job_id):
        """Every task of a job (an array's too) as {field: value} from scontrol."""
        text = self.run("scontrol", "-o", "show", "job", job_id).stdout
        return [dict(f.split("=", 1) for f in line.split() if "=" in f) for line in text.splitlines()]

    def wait(self, *job_ids, seconds=300):
        end = time.time() + seconds
        while time.time() < end:
            queued = self.run("squeue", "-h", "-o", "%i", "-j", ",".join(job_ids), check=False).stdout.split()
            if not queued:
                return
            time.sleep(0.5)
        pytest.fail(f"jobs {job_ids} still queued after {seconds} s: {self.run('squeue').stdout}")

    def stop(self):
        for d in reversed(self.daemons):
            if d.poll() is None:
                d.send_signal(signal.SIGTERM)
        for d in self.daemons:
            try:
                d.wait(timeout=15)
            except subprocess.TimeoutExpired:
                d.kill()


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("slurm"))
    try:
        c.start()
        yield c
    finally:
        c.stop()


@pytest.fixture(scope="module")
def plant(windcap, default_extract, tmp_path_factory):
    out = tmp_path_factory.mktemp("farm")
    windcap("synth-mesh", "--out", out / "mesh", "--triangles", 4000, "--levels", 3)
    windcap("bind", "--skeleton", default_extract / "skeleton.usda", "--mesh", out / "mesh" / "shrub.glb",
            "--out", out / "plant.usda", "--rigid-parts")
    return out / "plant.usda"


def frames(out):
    return sorted(p.name for p in out.glob("frame.*.exr"))


def partials(out):
    return [p for p in out.rglob("*") if p.name.endswith(".partial") or ".partial." in p.name]


def test_an_emitted_array_and_its_last_job_run_on_slurm(windcap, cluster, plant, tmp_path):
    """The array renders every frame once; the last job, submitted with afterok on the array,
    starts only once every task has ended and makes the contact sheet and the movie."""
    out = tmp_path / "r"
    windcap("render", plant, "--renderer", "povray", "--frames", "1001-1008", "--resolution", "64x48",
            "--spp", 1, "--chunk", 2, "--movie", "--emit-jobs", "slurm", tmp_path / "render.sh", "--out", out)
    lines = cluster.run("bash", tmp_path / "render.submit.sh").stdout.splitlines()
    ids = dict(line.split() for line in lines if line.strip())
    assert list(ids) == ["render", "finish"], lines
    array, finish = ids["render"], ids["finish"]
    waiting = cluster.job(finish)[0]
    assert waiting["Dependency"].startswith(f"afterok:{array}"), waiting["Dependency"]
    cluster.wait(array, finish)
    tasks, last = cluster.job(array), cluster.job(finish)[0]
    states = sorted({t["JobState"] for t in tasks})
    print(f"Slurm: array {array} of {len(tasks)} tasks {states}; last job {finish} {last['JobState']} "
          f"(submitted {waiting['Dependency']}), started {last['StartTime']}, the last task ended "
          f"{max(t['EndTime'] for t in tasks)}")
    assert len(tasks) == 4 and states == ["COMPLETED"] and last["JobState"] == "COMPLETED"
    assert last["StartTime"] >= max(t["EndTime"] for t in tasks)
    assert frames(out) == [f"frame.{c}.exr" for c in range(1001, 1009)]
    assert (out / "contact_sheet.png").is_file() and (out / "movie.mp4").is_file()
    # The sheet is the finish job's, made after every frame.
    assert (out / "contact_sheet.png").stat().st_mtime >= max(p.stat().st_mtime for p in out.glob("frame.*.png"))
    assert partials(out) == []


def test_a_task_cancelled_mid_render_and_resubmitted_renders_no_frame_twice(windcap, cluster, plant, tmp_path):
    out = tmp_path / "r"
    windcap("render", plant, "--renderer", "povray", "--frames", "1001-1012", "--resolution", "240x180",
            "--spp", 16, "--chunk", 12, "--emit-jobs", "slurm", tmp_path / "render.sh", "--out", out)
    array = cluster.run("sbatch", "--parsable", tmp_path / "render.sh").stdout.strip().split(";")[0]
    end = time.time() + 120
    while len(frames(out)) < 2 and time.time() < end:
        time.sleep(0.1)
    cluster.run("scancel", array)
    cluster.wait(array)
    state = cluster.job(array)[0]["JobState"]
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("frame.*.exr")}
    print(f"Slurm: task cancelled ({state}) with {len(before)} of 12 frames rendered")
    assert state == "CANCELLED" and 2 <= len(before) < 12
    # What the cancelled task left is whole: every frame there reads back, at its full size.
    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    for name in before:
        assert (mi.Bitmap(str(out / name)).width(), mi.Bitmap(str(out / name)).height()) == (240, 180)
    again = cluster.run("sbatch", "--parsable", tmp_path / "render.sh").stdout.strip().split(";")[0]
    cluster.wait(again)
    assert cluster.job(again)[0]["JobState"] == "COMPLETED"
    assert frames(out) == [f"frame.{c}.exr" for c in range(1001, 1013)]
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("frame.*.exr")}
    assert all(after[name] == t for name, t in before.items()), "a frame finished before was rendered again"
    assert partials(out) == []
