"""What a benchmark script prints, kept to be written to its results file with the conditions it was measured in:
the command, the date, the machine, a note about what else ran, and the load average before and after."""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import sys
from pathlib import Path


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, or ``"unknown"`` where the platform has none."""
    try:
        return ", ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"


class BenchLog:
    """Lines printed as they come and kept for :meth:`write`; opened with the command, date, machine (``machine_extra``
    appended, e.g. torch's threads), ``note`` when given, and the load average.

    :param note: a line about the conditions (what else was running).
    :param machine_extra: more about the machine, appended to its line.
    """

    def __init__(self, note: str = "", machine_extra: str = "") -> None:
        self.lines: list[str] = []
        self.say(f"command: python {shlex.join(sys.argv)}")
        self.say(f"date: {datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds')}")
        machine = f"{platform.machine()}, {os.cpu_count()} cpus, {platform.platform()}, Python {platform.python_version()}"
        self.say(f"machine: {machine}{', ' + machine_extra if machine_extra else ''}")
        if note:
            self.say(f"note: {note}")
        self.say(f"load average (1, 5, 15 min) before: {load_average()}")

    def say(self, line: str) -> None:
        """Print ``line`` and keep it."""
        print(line, flush=True)
        self.lines.append(line)

    def write(self, path: Path) -> None:
        """Close with the load average and write every line to ``path`` (its folder made if needed)."""
        self.say(f"load average (1, 5, 15 min) after: {load_average()}")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(self.lines) + "\n")
