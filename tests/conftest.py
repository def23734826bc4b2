"""Shared test set-up: ``tests/`` on the import path (for :mod:`point_tasks`, the tiny task env of the PERIL tests,
registered on import), and one torch thread per test module (tiny networks: more threads only contend)."""

from __future__ import annotations

from collections.abc import Iterator

import point_tasks  # noqa: F401  (registers PointTasks-v0)
import pytest
import torch as th


@pytest.fixture(autouse=True, scope="module")
def single_thread() -> Iterator[None]:
    """One torch thread for the module's tests."""
    threads = th.get_num_threads()
    th.set_num_threads(1)
    yield
    th.set_num_threads(threads)
