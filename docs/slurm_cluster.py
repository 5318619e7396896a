"""A Dask cluster on SLURM for `sphbench study NAME --scheduler-file FILE` (dask-jobqueue).

On a login node, with the cache on a shared file system:

    python docs/slurm_cluster.py --jobs 4 --workers-per-job 8 --threads 1 --memory 32GB \
        --walltime 02:00:00 --account ACCOUNT --scheduler-file ~/sphbench-scheduler.json &
    sphbench study convergence --scheduler-file ~/sphbench-scheduler.json \
        --cache /shared/sphbench-cache --threads 1
    python docs/slurm_cluster.py --print-job-script ...   # the batch script; needs no SLURM

Each job starts `workers-per-job` Dask worker processes of one Dask thread each (one case at a
time), books workers-per-job x threads CPUs and sets NUMBA_NUM_THREADS to `threads`, so the
workers do not oversubscribe the node. Stop with Ctrl-C: the jobs are cancelled.
"""
from __future__ import annotations

import argparse
import time


def make_cluster(workers_per_job=8, threads=1, memory="32GB", walltime="02:00:00",
                 account=None, queue=None, **kwargs):
    from dask_jobqueue import SLURMCluster
    return SLURMCluster(
        cores=workers_per_job,                  # Dask threads per job: one per worker process
        processes=workers_per_job,
        job_cpu=workers_per_job * threads,      # CPUs booked: numba's threads included
        memory=memory, walltime=walltime, account=account, queue=queue,
        job_script_prologue=[f"export NUMBA_NUM_THREADS={threads}",
                             "export OMP_NUM_THREADS=1"],
        **kwargs)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--workers-per-job", type=int, default=8)
    p.add_argument("--threads", type=int, default=1, help="numba threads per case")
    p.add_argument("--memory", default="32GB", help="per job")
    p.add_argument("--walltime", default="02:00:00")
    p.add_argument("--account")
    p.add_argument("--queue")
    p.add_argument("--scheduler-file", default="sphbench-scheduler.json")
    p.add_argument("--print-job-script", action="store_true")
    a = p.parse_args(argv)
    cluster = make_cluster(a.workers_per_job, a.threads, a.memory, a.walltime, a.account,
                           a.queue)
    try:
        if a.print_job_script:
            print(cluster.job_script())
            return 0
        from distributed import Client
        client = Client(cluster)
        client.write_scheduler_file(a.scheduler_file)
        cluster.scale(jobs=a.jobs)
        print(f"scheduler {cluster.scheduler_address}; file {a.scheduler_file}; Ctrl-C stops")
        while True:
            time.sleep(60)
    except KeyboardInterrupt:
        return 0
    finally:
        cluster.close()


if __name__ == "__main__":
    raise SystemExit(main())
