"""Benchmarks of diffdrive-calib, run on demand: ``python -m bench`` (see :mod:`bench.run`).

Each part is a module exposing ``measure(repeats: int) -> list[dict]``: rows with keys
``case``, ``figure``, ``unit``, ``baseline``, ``baseline_figure`` (medians over ``repeats``,
the baseline measured in the same run). Never imported by the package or the tests' timings.
"""
