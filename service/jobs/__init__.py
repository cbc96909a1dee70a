"""Background jobs: the scheduler (process pool or Dask cluster, progress, cancellation), the
repository (their rows and compact results in SQLite), retention, cost estimates and the job
functions themselves.

Modules: scheduler (:class:`JobRunner`, which the routes use), repository (every SQL statement
on the jobs' tables), worker (what runs in a pool process around a job function), fanout (one
job as many Dask tasks), cluster (the Dask cluster's workers run this very project), functions
(what a job computes), store (result blobs), cost (seconds per pose, learnt), retention (which
finished jobs to delete).
"""
