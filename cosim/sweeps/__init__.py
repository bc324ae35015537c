"""Sweeps and Monte Carlo studies: one scenario, many parameter sets, run in worker processes.

The command is ``python cosim/sweep.py`` (console script wmr-sweep, with the summary and
replay subcommands; examples in driver.py,
the study file format in study.py, the output folder in results.py).  The modules, in
the order a study goes through them:

  study.py     the study file: read, check and expand into cases (grid, seeded draws)
  driver.py    running a study: checks, progress, --resume, the summary files, exit status
  engines.py   where batches run, and the batch size: this process (--workers 1)
  cluster.py   batches as dask tasks: an embedded LocalCluster or a running scheduler,
               the plugin that ships the FMUs (the only module that imports dask)
  worker.py    one case in a worker: staged FMU files, kept Masters, its row
  results.py   the output folder: study.json, parts/*.parquet, results.parquet
  summary.py   statistics per group and controller, as text or Markdown

A case runs through cosim.engine.runner.run_one, as every run of cosim/run.py does.
"""
import importlib

# name -> the module that defines it, imported on first use (PEP 562): a case process
# imports cosim.sweeps.casechild and must not pay for the driver, pyarrow or dask
_EXPORTS = {
    "run_main": "driver", "study_fmus": "driver",
    "batch_size": "engines", "run_inprocess": "engines",
    "connect": "cluster", "run_dask": "cluster", "start_local_cluster": "cluster",
    "read_info": "results", "read_parts": "results", "read_results": "results",
    "sample_seed": "cases",
    "Factor": "study", "Study": "study", "load_study": "study",
    "format_summary": "summary", "summarize": "summary",
    "case_row": "worker", "run_batch": "worker", "run_case": "worker",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
