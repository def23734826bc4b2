"""``benchmarks/reproduce.py --address`` on a real Ray cluster of two nodes on this machine (a head started with
``ray start --head`` and a worker node joined to it with ``ray start --address``, each with its own temporary
folder): every run's JSON and model reach the driver through Ray, though each trial works in a folder of its node's
that the driver never reads; a trial whose worker process is killed once is run again and finishes; a trial killed on
every try fails the sweep with the finished runs kept."""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

pytest.importorskip("ray.tune")

REPO = Path(__file__).resolve().parent.parent
TINY = ["n_train_tasks=6", "n_test_tasks=2", "meta_batch_size=2", "tasks_per_epoch=2", "pretraining_steps=2"]
TINY += ["gradient_steps=2", "steps_prior=20", "steps_posterior=20", "initial_steps=20"]
#: the sweep's run names at TINY (``reproduce.run_name``: the overrides, sorted, tag the name)
TAG = "".join(f"+{pair}" for pair in sorted(TINY))
#: a node's object store: small, the machine's memory is shared (Ray's floor is 75 MiB)
OBJECT_STORE = str(100 * 1024 * 1024)
#: the nodes' addresses: loopback addresses other than 127.0.0.1, which Ray replaces by the machine's own network
#: address, so that every connection of the cluster stays on loopback
HEAD_HOST, WORKER_HOST = "127.0.0.2", "127.0.0.3"


def run_file(seed: int) -> str:
    return f"Reach2D-v0_peril{TAG}_s{seed}_cpu.json"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Cluster:
    address: str
    env: dict[str, str]
    root: Path  # the nodes' temporary folders: Ray's sessions, the trials' working directories
    kill_once_marker: Path


def _start_node(command: list[str], env: dict[str, str], log: Path, procs: list[subprocess.Popen[bytes]]) -> None:
    """Start ``ray start --block ...`` (its own process group) and wait until its node is up."""
    with log.open("wb") as out:
        procs.append(subprocess.Popen(command, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True))
    deadline = time.monotonic() + 60
    while b"Ray runtime started" not in log.read_bytes():
        if procs[-1].poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{' '.join(command[:3])} did not start:\n{log.read_text()[-3000:]}")
        time.sleep(0.2)


def _descendants(roots: list[int]) -> list[int]:
    """The processes under ``roots`` (Ray's workers leave their process group, not their parent raylet)."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = [], list(roots)
    while todo:
        pid = todo.pop()
        found.append(pid)
        todo.extend(children.get(pid, []))
    return found


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    """Stop the nodes this test started, and only them: SIGTERM to each ``ray start``'s process group, then SIGKILL to
    every process under them still alive."""
    pids = _descendants([p.pid for p in procs])
    for proc in procs:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + 3  # a moment to stop cleanly; nothing of theirs is needed after the test
    while any(p.poll() is None for p in procs) and time.monotonic() < deadline:
        time.sleep(0.2)
    for pid in set(pids + _descendants([p.pid for p in procs])):
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    for proc in procs:
        proc.wait()


@pytest.fixture
def cluster() -> Iterator[Cluster]:
    """A head node and a worker node, one CPU each, on this machine; stopped at the end, whatever the test did."""
    root = Path(tempfile.mkdtemp(prefix="rc", dir="/tmp"))  # short: Ray's socket paths are limited to 107 characters
    port = free_port()
    marker = root / "killed_once"
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "RAY_DISABLE_DOCKER_CPU_WARNING": "1",
        "RAY_USAGE_STATS_ENABLED": "0",
        "RAY_AUTH_TOKEN": secrets.token_hex(32),  # this cluster's own token (Ray's token authentication)
        "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "1",  # a cluster of several nodes (conftest keeps a local Ray local)
        # run s1 is killed on its first try, run s2 on every try
        "REPRODUCE_KILL_TRIAL": f"{run_file(1)[:-5]}:{marker},{run_file(2)[:-5]}",
    }
    node = [str(Path(sys.executable).parent / "ray"), "start", "--block"]
    node += ["--num-cpus", "1", "--object-store-memory", OBJECT_STORE, "--disable-usage-stats"]
    head = [*node, "--node-ip-address", HEAD_HOST, "--head", "--port", str(port), "--include-dashboard=false"]
    head += ["--dashboard-port", str(free_port()), "--ray-client-server-port", str(free_port())]
    head += ["--temp-dir", str(root / "head")]
    worker = [*node, "--node-ip-address", WORKER_HOST, "--address", f"{HEAD_HOST}:{port}", "--temp-dir", str(root / "worker")]
    procs: list[subprocess.Popen[bytes]] = []
    try:
        _start_node(head, env, root / "head.log", procs)
        _start_node(worker, env, root / "worker.log", procs)
        yield Cluster(f"{HEAD_HOST}:{port}", env, root, marker)
    finally:
        _stop(procs)
        shutil.rmtree(root, ignore_errors=True)


def _sweep(cluster: Cluster, seeds: list[int], max_failures: int) -> list[str]:
    command = [sys.executable, str(REPO / "benchmarks" / "reproduce.py"), "--address", cluster.address]
    command += ["--families", "Reach2D-v0", "--methods", "peril", "--seeds", *map(str, seeds)]
    command += ["--n-timesteps", "200", "--eval-freq", "100", "--n-trials", "1", "--n-rollouts", "1"]
    # relative: the driver's folder, which a trial working on its node could not reach by this name
    command += ["--out-dir", "results", "--max-failures", str(max_failures), "--set", *TINY]
    return command


@pytest.mark.timeout(180)
def test_a_sweep_on_a_two_node_cluster_brings_every_run_back_and_survives_killed_trials(
    cluster: Cluster, tmp_path: Path
) -> None:
    driver = tmp_path / "driver"
    driver.mkdir()
    results = driver / "results"
    run = {"cwd": driver, "env": cluster.env, "capture_output": True, "text": True, "timeout": 120}
    first = subprocess.run(_sweep(cluster, [0, 1], 2), **run)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    assert "2 runs, 0 done, 2 to run" in first.stdout
    assert cluster.kill_once_marker.exists()  # s1's first try was killed, and a later try finished it
    assert sorted(p.name for p in results.glob("*.json")) == [run_file(s) for s in (0, 1)]
    assert sorted(p.name for p in (results / "models").glob("*.zip")) == [run_file(s)[:-5] + ".zip" for s in (0, 1)]
    trial_dirs = list(cluster.root.glob("*/session_*/artifacts/*/reproduce/working_dirs/*"))
    assert {d.relative_to(cluster.root).parts[0] for d in trial_dirs} == {"head", "worker"}  # both nodes ran trials
    kept = {p.name: p.read_bytes() for p in results.glob("*.json")}

    # s2 is killed on every try (1 + 1 retry), s3 finishes: the sweep fails, naming s2, and keeps s3 and the rest
    second = subprocess.run(_sweep(cluster, [0, 1, 2, 3], 1), **run)
    assert second.returncode != 0
    assert "4 runs, 2 done, 2 to run" in second.stdout
    assert f"1 of 2 runs failed on all 2 tries (1 finished and kept):\n  {run_file(2)[:-5]}" in second.stderr
    assert sorted(p.name for p in results.glob("*.json")) == [run_file(s) for s in (0, 1, 3)]
    assert all((results / name).read_bytes() == data for name, data in kept.items())  # not run again
