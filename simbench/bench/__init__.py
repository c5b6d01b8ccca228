"""The bench: scene suites rendered (cached), processed by the rimproc library, scored, judged against a baseline.

A *suite* (YAML, :mod:`~simbench.bench.suite`) lists scene entries; each
names its scene file, seed, frame count and the *stages* that process it
(``decode``, ``distance``, ``warmup``, ``geometry``, ``tracking``).
:func:`run_bench` renders every recording the stages read through the cache
(:mod:`~simbench.bench.cache`), runs the stages (:mod:`~simbench.bench.stages`,
each a call of rimproc library functions scored against the truth) as a task
graph on the shared executor (:mod:`rimproc.executor`: in-process, local
processes or Dask), collects ``results.json`` (:mod:`~simbench.bench.run`),
writes ``report.html`` (:mod:`~simbench.bench.report`) and gives the verdict
against a baseline (:mod:`~simbench.bench.baseline`).
"""

from simbench.bench.baseline import (METRICS, MetricSpec, Regression, compare_baseline, flatten_metrics,
                                     load_baseline, make_baseline, write_baseline, write_json)
from simbench.bench.cache import FIXED_CREATED, cache_key, code_version, default_cache_dir, render_cached, sha256_file
from simbench.bench.run import BenchRun, assemble_results, build_graph, run_bench, run_graph
from simbench.bench.stages import STAGE_FUNCTIONS, StageFailure
from simbench.bench.suite import HOLDOUT_SEED_OFFSET, STAGES, TRACKING_METHODS, SceneEntry, Suite, load_suite

__all__ = ["Suite", "SceneEntry", "load_suite", "code_version", "cache_key", "render_cached", "sha256_file",
           "default_cache_dir", "FIXED_CREATED", "build_graph", "run_graph", "run_bench", "assemble_results",
           "BenchRun", "compare_baseline", "make_baseline", "load_baseline", "write_baseline", "write_json",
           "STAGES", "TRACKING_METHODS", "HOLDOUT_SEED_OFFSET", "MetricSpec", "METRICS", "flatten_metrics",
           "Regression", "StageFailure", "STAGE_FUNCTIONS"]
