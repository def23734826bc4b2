"""Shared test set-up: ``tests/`` on the import path (for :mod:`point_tasks`, the tiny task env of the PERIL tests,
registered on import), one torch thread per test module (tiny networks: more threads only contend), and a local
Ray on loopback."""

from __future__ import annotations

import os
from collections.abc import Iterator

import point_tasks  # noqa: F401  (registers PointTasks-v0)
import pytest
import torch as th

# A local Ray (the sweep's and the tuning's tests) takes the machine's network address for its node unless told that
# it runs no cluster; then it stays on 127.0.0.1. The cluster test sets it back for the nodes it starts.
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")


@pytest.fixture(autouse=True, scope="module")
def single_thread() -> Iterator[None]:
    """One torch thread for the module's tests."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
