"""``python benchmarks/report``: regenerate ``benchmarks/RESULTS.md`` and its figures (:func:`report.cli.main`; its
options with ``--help``)."""

from __future__ import annotations

import sys
from pathlib import Path

if not __package__:
    # run as a folder: the import path starts at this folder, where the report's own module names would shadow others;
    # benchmarks/ instead, where ``report`` and the benchmarks it imports are found
    sys.path[0] = str(Path(__file__).resolve().parents[1])

from report.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
