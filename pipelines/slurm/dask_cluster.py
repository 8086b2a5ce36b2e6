"""Elastic runs on SLURM with dask-jobqueue: start a SLURMCluster, then point graspforge at it.

    pip install 'graspforge[slurm]'
    python pipelines/slurm/dask_cluster.py &          # prints the scheduler address
    graspforge simulate --executor dask --scheduler tcp://HOST:PORT

Workers are SLURM jobs that come and go (``adapt``); a worker that is pre-empted mid-unit
loses nothing that was committed, and dask reschedules its unit (units are idempotent).
"""

from __future__ import annotations

import time

from dask_jobqueue import SLURMCluster

if __name__ == "__main__":
    cluster = SLURMCluster(
        cores=32,                 # one worker process per core: MuJoCo is single-threaded per unit
        processes=32,
        memory="64GB",
        walltime="12:00:00",
        job_extra_directives=["--output=logs/dask-worker-%j.log"],
        job_script_prologue=["export GRASPFORGE_WORKSPACE=/shared/graspforge-data"],
    )
    cluster.adapt(minimum_jobs=1, maximum_jobs=50)
    print(cluster.scheduler_address, flush=True)
    while True:
        time.sleep(60)
