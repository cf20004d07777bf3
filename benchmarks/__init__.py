"""The benchmark scripts: each is run from the repository root as ``python -m benchmarks.<name>``.

They share one harness, :mod:`benchmarks.harness` (resumable rows, CSV / JSON, medians, tables,
plots, the run backends); each script keeps only its experiment. Nothing in ``stressbot_gym`` imports
this package. The page docs/benchmarks.md lists every script and where its figures are.
"""
