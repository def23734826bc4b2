"""The generator of ``benchmarks/RESULTS.md`` and its figures, from the reproduction sweep's JSONs and the committed
benchmark outputs under ``benchmarks/results/``: one module per part of the report (:mod:`report.runs` loads and
groups the runs, the others each render a section), :mod:`report.cli` puts them together.

    python benchmarks/report                      # regenerate benchmarks/RESULTS.md and its figures

The modules also import the benchmarks they share the protocol with (``bench_learning``, ``reproduce``), so
``benchmarks/`` is on the import path wherever ``report`` is imported.
"""
