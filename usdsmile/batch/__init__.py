"""Batches: many usdsmile tasks from one JOBS file, on a local pool, a Dask cluster or a farm.

``jobs`` reads the file, ``plan`` parses each task with the command's own parser and
orders them by what they read and write, ``journal`` records what finished so a rerun
skips it, ``worker`` runs one task in a long-lived process, ``engines`` drives the local
pool or Dask, ``openjd`` writes an Open Job Description bundle, ``report`` summarises.
See docs/batch.md.
"""

from usdsmile.batch.run import Outcome, run_batch

__all__ = ["Outcome", "run_batch"]
