"""Progress of :meth:`PERIL.learn <sb3_peril.PERIL.learn>` and ``sb3-peril demos``: what each phase does and how far
it is.

With ``verbose >= 1`` each phase (the demonstrations, the initial collection, pre-training, each epoch's collection
and update) prints a line when it starts or ends and, in between, one at most every :data:`REPORT_INTERVAL` seconds,
as SB3 prints its own lines (``print``); ``verbose=0`` prints nothing. With ``progress_bar=True`` the description of
SB3's progress bar (:class:`~stable_baselines3.common.callbacks.ProgressBarCallback`, which counts env steps) names
the phase and its progress, so that the bar moves on through the phases that take no env step (pre-training, the
updates).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

#: the most seconds between two lines of one phase (its first and last lines are printed whatever the time)
REPORT_INTERVAL = 10.0
#: the most seconds between two changes of the progress bar's description (each one redraws the bar)
BAR_INTERVAL = 0.5


def progress_bar_of(callback: Any) -> Any | None:
    """The tqdm bar of the :class:`~stable_baselines3.common.callbacks.ProgressBarCallback` in ``callback`` (a
    callback or a, possibly nested, :class:`~stable_baselines3.common.callbacks.CallbackList`); ``None`` without one
    or before its training started.

    :param callback: the callback ``learn`` runs.
    """
    from stable_baselines3.common.callbacks import CallbackList, ProgressBarCallback

    if isinstance(callback, ProgressBarCallback):
        return getattr(callback, "pbar", None)
    if isinstance(callback, CallbackList):
        for inner in callback.callbacks:
            bar = progress_bar_of(inner)
            if bar is not None:
                return bar
    return None


class PhaseProgress:
    """The progress of one phase of ``learn``: lines on stdout with ``verbose >= 1``, the progress bar's description.

    :param label: the phase, as its lines start (``"Pre-training"``, ``"Epoch 3/12"``).
    :param total: the units of work the phase has (steps, tasks).
    :param unit: what a unit is (``"steps"``, ``"tasks"``).
    :param verbose: the model's verbosity.
    :param bar: SB3's progress bar (:func:`progress_bar_of`), ``None`` without one.
    """

    def __init__(self, label: str, total: int, unit: str, verbose: int = 0, bar: Any = None) -> None:
        self.label, self.total, self.unit = label, int(total), unit
        self.verbose, self.bar = verbose, bar
        self.started = self._printed = time.perf_counter()
        self._shown = -math.inf

    def elapsed(self) -> float:
        """Seconds since the phase started."""
        return time.perf_counter() - self.started

    def say(self, text: str) -> None:
        """Print ``<label>: <text>`` with ``verbose >= 1``, and name the phase on the progress bar.

        :param text: what the phase does, or did.
        """
        self._printed = time.perf_counter()
        if self.verbose >= 1:
            print(f"{self.label}: {text}", flush=True)
        self._describe(f"{self.label}")

    def update(self, done: int, detail: Callable[[], str] | None = None) -> None:
        """``done`` units of the phase are done: a line ``<label>: <done>/<total> <unit>`` (with ``detail()`` after
        a comma) where :data:`REPORT_INTERVAL` seconds passed since the last one; the bar's description at most every
        :data:`BAR_INTERVAL` seconds.

        :param done: the units done so far.
        :param detail: what else to print (called only for a line, e.g. the mean loss since the last one).
        """
        now = time.perf_counter()
        if self.verbose >= 1 and now - self._printed >= REPORT_INTERVAL:
            self._printed = now
            extra = f", {detail()}" if detail is not None else ""
            print(f"{self.label}: {done}/{self.total} {self.unit}{extra} ({now - self.started:.0f} s)", flush=True)
        if self.bar is not None and now - self._shown >= BAR_INTERVAL:
            self._describe(f"{self.label} {done}/{self.total} {self.unit}")

    def _describe(self, text: str) -> None:
        if self.bar is not None:
            self._shown = time.perf_counter()
            self.bar.set_description(text, refresh=True)
