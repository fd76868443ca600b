"""scripts/slurm_render.sbatch: array tasks map to `--shard I/N`; on a single-node Slurm when one
can be started here (Debian's slurm-wlm with auth/none, which scripts/setup_test.sh installs as
root; the test starts its own slurmctld and slurmd and stops them after)."""

import os
import shutil
import socket
import subprocess
import sys
import time

import pytest

from clitools import tree_digest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "scripts", "slurm_render.sbatch")
DATAGEN = os.path.join(os.path.dirname(sys.executable), "datagen")
RENDER_ARGS = ["--size", "96x72", "--views-per-scene", "2", "--seed", "7", "scene.objects=[1,2]",
               "scene.distractors=[0,0]"]
ENV = {**os.environ, "PYOPENGL_PLATFORM": "egl", "OMP_NUM_THREADS": "1", "LP_NUM_THREADS": "1",
       "DATAGEN": DATAGEN}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("one") / "train"
    subprocess.run([DATAGEN, "render", "--scenes", "3", "--out", str(out), "--quiet", *RENDER_ARGS],
                   check=True, env=ENV)
    return tree_digest(out)


def _task(out, task_id, first, last, count=None):
    env = {**ENV, "SLURM_ARRAY_TASK_ID": str(task_id), "SLURM_ARRAY_TASK_MIN": str(first),
           "SLURM_ARRAY_TASK_MAX": str(last), "SLURM_CPUS_PER_TASK": "1"}
    if count is not None:
        env["SLURM_ARRAY_TASK_COUNT"] = str(count)
    return subprocess.run(["bash", SCRIPT, str(out), "3", *RENDER_ARGS], env=env,
                          capture_output=True, text=True)


def test_array_tasks_map_to_shards_and_make_the_same_bytes(reference, tmp_path):
    out = tmp_path / "array" / "train"
    for task in (2, 0, 1):                         # a 0-based array, tasks in any order
        done = _task(out, task, 0, 2, 3)
        assert done.returncode == 0, done.stderr
        assert "1 scenes rendered" in done.stdout
    assert tree_digest(out) == reference


def test_wrong_arrays_are_refused(tmp_path):
    bad = _task(tmp_path / "o", 1, 1, 4, 2)      # ids 1-4 but 2 tasks: not step 1
    assert bad.returncode == 2 and "contiguous" in bad.stderr
    missing = subprocess.run(["bash", SCRIPT, str(tmp_path / "o"), "3"], env=ENV, capture_output=True, text=True)
    assert missing.returncode != 0 and "sbatch --array" in missing.stderr
    assert not (tmp_path / "o").exists()


def _slurm_missing():
    tools = [t for t in ("slurmctld", "slurmd", "sbatch") if shutil.which(t) is None]
    if tools:
        return f"Slurm is not installed here (no {', '.join(tools)}; Debian: apt-get install slurm-wlm)"
    plugins = [os.path.join(d, "auth_none.so") for d in ("/usr/lib/x86_64-linux-gnu/slurm-wlm",
                                                          "/usr/lib/slurm", "/usr/lib64/slurm")]
    if not any(os.path.exists(p) for p in plugins):
        return "this Slurm has no auth/none plugin (a throw-away single-node cluster needs it)"
    if os.geteuid() != 0:
        return "a single-node slurmd needs root here"
    return None


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SLURM_CONF = """ClusterName=datagentest
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
SlurmctldPort={ctld_port}
SlurmdPort={d_port}
AuthType=auth/none
CredType=cred/none
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/slurmctld.log
SlurmdLogFile={d}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/builtin
NodeName=node1 NodeAddr=127.0.0.1 CPUs=2 RealMemory=500 State=UNKNOWN
PartitionName=debug Nodes=node1 Default=YES MaxTime=INFINITE State=UP
"""


@pytest.mark.slow
@pytest.mark.skipif(_slurm_missing() is not None, reason=str(_slurm_missing()))
def test_on_a_single_node_slurm(reference, tmp_path):
    d = tmp_path / "slurm"
    (d / "state").mkdir(parents=True)
    (d / "spool").mkdir()
    conf = d / "slurm.conf"
    conf.write_text(SLURM_CONF.format(d=d, ctld_port=_free_port(), d_port=_free_port()))
    env = {**ENV, "SLURM_CONF": str(conf)}
    daemons = [subprocess.Popen(["slurmctld", "-D", "-f", str(conf)], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            if subprocess.run(["sinfo", "-h"], env=env, capture_output=True).returncode == 0:
                break
            time.sleep(0.3)
        daemons.append(subprocess.Popen(["slurmd", "-D", "-f", str(conf), "-N", "node1"], env=env,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        while time.time() < deadline:
            state = subprocess.run(["sinfo", "-h", "-o", "%T"], env=env, capture_output=True, text=True)
            if state.stdout.strip() == "idle":
                break
            time.sleep(0.3)
        else:
            pytest.fail(f"the single-node cluster did not come up: {(d / 'slurmctld.log').read_text()[-500:]}")
        out = tmp_path / "cluster" / "train"
        job = subprocess.run(["sbatch", "--wait", "--array=1-3", "--cpus-per-task=1", f"--chdir={tmp_path}",
                              SCRIPT, str(out), "3", *RENDER_ARGS], env=env, capture_output=True, text=True,
                             timeout=300)
        logs = "".join(p.read_text() for p in tmp_path.glob("datagen-render-*.out"))
        assert job.returncode == 0, job.stderr + logs
        assert len(list(tmp_path.glob("datagen-render-*.out"))) == 3 and logs.count("1 scenes rendered") == 3
        assert tree_digest(out) == reference
    finally:
        for p in reversed(daemons):
            p.terminate()
        for p in daemons:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
