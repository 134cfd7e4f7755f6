"""Do the BLAS/OpenMP thread pools of a worker spin?  (issue 12, item 4)

Runs the same campaign trials in two process pools of ``--jobs`` workers (default 2): one whose
initializer is the runner's (``executors._init_worker``: native threads pinned to 1), one whose
initializer only ignores signals (as before).  Per trial it reports the process's CPU time, the
main thread's, their difference (CPU burnt by other threads: OpenBLAS's pool woken by SciPy's
``expm`` in ``Admittance.__init__``, spinning on the core of the other worker) and the threads
alive at the end.  Same run, interleaved, so the ratio is what counts.

    PYTHONPATH=src python benchmarks/bench_worker_threads.py [--trials 6] [--duration 10]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor


def _plain_init(main_pid: int) -> None:
    from dqadmittance.experiments.executors import _ignore_sigint

    _ignore_sigint()


def _pinned_init(main_pid: int) -> None:
    from dqadmittance.experiments.executors import _init_worker

    _init_worker(main_pid)


def one_trial(request):
    from dqadmittance.experiments.trials import simulate

    p0, t0, w0 = time.process_time(), time.thread_time(), time.perf_counter()
    simulate(request)
    p1, t1, w1 = time.process_time(), time.thread_time(), time.perf_counter()
    return {"process_s": p1 - p0, "main_thread_s": t1 - t0, "other_threads_s": (p1 - p0) - (t1 - t0),
            "wall_s": w1 - w0, "threads": len(os.listdir("/proc/self/task"))}


def run(requests, init, jobs):
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["numpy", "scipy.linalg", "dqadmittance.experiments.campaign", "dqadmittance.sim.trial"])
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=init, initargs=(os.getpid(),)) as pool:
        t0 = time.perf_counter()
        out = list(pool.map(one_trial, requests))
    return out, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=6)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    from dqadmittance.experiments.campaign import campaign_requests
    from dqadmittance.experiments.config import load_config

    cfg = load_config(None, {"campaign.duration": a.duration, "campaign.trials_per_start": 1})
    reqs = (campaign_requests(cfg) * a.trials)[: a.trials]
    rows = {}
    for label, init in (("unpinned", _plain_init), ("pinned", _pinned_init), ("unpinned again", _plain_init), ("pinned again", _pinned_init)):
        res, wall = run(reqs, init, a.jobs)
        rows[label] = res
        mean = lambda k: sum(r[k] for r in res) / len(res)  # noqa: E731
        print(f"{label:15s}: wall {wall:6.2f} s for {len(res)} trials; per trial: CPU {mean('process_s'):.3f} s, "
              f"main thread {mean('main_thread_s'):.3f} s, other threads {mean('other_threads_s'):.3f} s, "
              f"threads at the end {max(r['threads'] for r in res)}")


if __name__ == "__main__":
    main()
