"""``lashgen synth --backend ray`` on a local Ray: exactly n samples, the same labels and meta
as the local backend, a killed actor or driver costs a retry or a resume and never a
partial or duplicate row, and a dataset begun locally is finished on Ray."""

import os
import signal
import subprocess
import sys
import time

import pytest

ray = pytest.importorskip("ray")

from lashgen.synth.config import defaults  # noqa: E402
from lashgen.synth.manifest import read_rows  # noqa: E402
from lashgen.synth.runner import run_synth  # noqa: E402
from lashgen.synth.verify import verify_dataset  # noqa: E402

TINY = ["--width", "64", "--height", "48", "--spp", "2"]
LABELS = ("matte", "instances", "classes", "depth", "meta")


def tiny_config():
    cfg = defaults()
    cfg["image"].update(width=64, height=48, spp=2)
    return cfg


@pytest.fixture(scope="session")
def ray_address():
    """One local Ray of 2 CPUs for every test here (starting Ray takes seconds)."""
    # address "local": a new Ray of our own, even where another Ray runs on this machine
    ctx = ray.init(address="local", num_cpus=2, log_to_driver=False, include_dashboard=False,
                   object_store_memory=200 * 2 ** 20)
    yield ctx.address_info["gcs_address"]
    ray.shutdown()


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("local") / "d"
    assert run_synth(tiny_config(), n=4, out_dir=out, seed=1, quiet=True) == (4, 0)
    return out


def label_digests(out):
    rows, problems = read_rows(out)
    assert not problems
    return {r["index"]: {k: r["files"][k]["sha256"] for k in LABELS} for r in rows}


def indices(out):
    return sorted(r["index"] for r in read_rows(out)[0])


class Stop(Exception):
    pass


def test_half_made_locally_finished_on_ray_with_the_local_labels(ray_address, local_reference, tmp_path):
    out = tmp_path / "d"

    def stop_after_two(event, index, pid):
        if event == "written" and len(read_rows(out)[0]) == 2:
            raise Stop

    with pytest.raises(Stop):
        run_synth(tiny_config(), n=4, out_dir=out, seed=1, quiet=True, on_event=stop_after_two)
    assert indices(out) == [0, 1]
    assert run_synth(tiny_config(), n=4, out_dir=out, seed=1, quiet=True, backend="ray", workers=2) == (4, 0)
    assert indices(out) == [0, 1, 2, 3] and verify_dataset(out) == []
    # same (seed, index) -> byte-identical labels and meta, whichever backend made them
    assert label_digests(out) == label_digests(local_reference)


def test_an_actor_killed_mid_sample_costs_a_retry_not_a_row(ray_address, tmp_path):
    out, said, killed = tmp_path / "d", [], []

    def kill_on_assign(event, index, pid):
        if event == "assigned" and index == 1 and not killed:
            os.kill(pid, signal.SIGKILL)  # as the OOM killer or a segfault would
            killed.append(pid)

    done = run_synth(tiny_config(), n=3, out_dir=out, seed=1, quiet=True, backend="ray", workers=1,
                     on_event=kill_on_assign, log=said.append)
    assert killed and done == (3, 0)
    assert any("worker for sample 1 died" in s and "retrying" in s for s in said)
    rows, problems = read_rows(out)
    assert not problems and sorted(r["index"] for r in rows) == [0, 1, 2]  # no duplicate row
    assert verify_dataset(out) == []


def test_a_killed_ray_driver_resumes_exactly(ray_address, tmp_path):
    out = tmp_path / "d"
    cmd = [sys.executable, "-m", "lashgen", "synth", "--n", "4", "--out", str(out), "--quiet", "--seed", "1", *TINY,
           "--backend", "ray", "--address", ray_address, "--workers", "1"]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and p.poll() is None:  # kill as soon as the first sample has landed
        if (out / "manifest.jsonl").exists() and read_rows(out)[0]:
            break
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    assert 1 <= len(read_rows(out)[0]) < 4
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert indices(out) == [0, 1, 2, 3] and verify_dataset(out) == []


TWO_NODES = """
import sys
import ray
from ray.cluster_utils import Cluster
from lashgen.synth.config import defaults
from lashgen.synth.runner import run_synth
cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
cluster.add_node(num_cpus=1)
ray.init(address=cluster.address, log_to_driver=False)
cfg = defaults()
cfg["image"].update(width=64, height=48, spp=2)
pids = set()
print(run_synth(cfg, n=3, out_dir=sys.argv[1], seed=1, quiet=True, backend="ray",
                on_event=lambda e, i, pid: pids.add(pid) if e == "assigned" else None), len(pids))
ray.shutdown()
cluster.shutdown()
"""


@pytest.mark.slow
def test_two_one_cpu_nodes_share_the_run(tmp_path, local_reference):
    out = tmp_path / "d"
    r = subprocess.run([sys.executable, "-c", TWO_NODES, str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split()[-3:] == ["(3,", "0)", "2"]  # 3 finished, 0 failed, by 2 actors (one per node)
    assert verify_dataset(out) == []
    ref = label_digests(local_reference)
    assert label_digests(out) == {i: ref[i] for i in range(3)}


def test_cli_refuses_a_bad_worker_size(tmp_path):
    r = subprocess.run([sys.executable, "-m", "lashgen", "synth", "--n", "1", "--out", str(tmp_path / "d"), *TINY,
                        "--backend", "ray", "--cpus-per-worker", "0"], capture_output=True, text=True)
    assert r.returncode == 2 and "--cpus-per-worker" in r.stderr
