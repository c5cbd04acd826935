"""Agents x seeds, trained in parallel: on the local cores, or on a Ray cluster.

    dlreward sweep --agents baseline lcr1 lcr2 lcrs2 pbrs2 --seeds 0 1 2 --out runs/ --workers 2

Each job is one `train` call into `<out>/<agent>-seed<seed>`, always with resume: a sweep that
is started again continues unfinished runs from their checkpoints and skips finished ones.

- `--backend local` (default): a `concurrent.futures.ProcessPoolExecutor` with `--workers`
  processes (spawned, one torch thread each); a job that fails is reported and the others go on.
  Where the OS allows it (Linux) and there are at least as many CPUs as workers, each worker is
  pinned to a CPU of its own: two jitted-loop runs side by side on a 2-core machine ran at
  920 steps/s each unpinned and 1,120 pinned (`docs/experiments.md`). A worker ends when the
  sweep process does (killed, or its terminal closed), so that no orphan trains on beside the
  next sweep over the same folder.
- `--backend ray`: one Ray task per job (`num_cpus=1`), on the cluster at `--ray-address` or a
  local Ray instance. Ray is an optional extra (`pip install 'dlreward[ray]'`); the run folders
  must be on storage that every Ray node can reach.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from dlreward.experiments.config import ExperimentError, TrainConfig
from dlreward.experiments.train import train, train_together, warnings_for


def run_folder(out: Path, agent: str, seed: int) -> Path:
    return Path(out) / f"{agent}-seed{seed}"


def sweep_jobs(base: TrainConfig, agents, seeds, out: Path) -> list:
    """(config, run folder) for every agent and seed, seed by seed: every agent's first seed
    before any agent's second, so that a study stopped part way has all agents on the seeds it
    has. The base config's other fields are shared."""
    jobs = []
    for seed in seeds:
        for agent in agents:
            config = dataclasses.replace(base, agent=agent, seed=seed, progress_bar=False)
            config.resolved()  # report bad agents or values before anything starts
            jobs.append((config, run_folder(out, agent, seed)))
    return jobs


def together(jobs: list, seeds_together: int) -> list:
    """The jobs as lists of up to `seeds_together` runs of one agent each (one process each),
    in the order of each list's first run."""
    grouped: list[list] = []
    open_group: dict[str, list] = {}
    for config, run in jobs:
        group = open_group.get(config.agent)
        if group is None or len(group) == seeds_together:
            group = open_group[config.agent] = []
            grouped.append(group)
        group.append((config, run))
    return grouped


def run_job(job: list) -> list:
    """One sweep job (in a worker process or Ray task): its runs trained, resuming those that
    exist; several runs of a job are stepped together (`train.train_together`)."""
    if len(job) == 1:
        return [train(job[0][0], job[0][1], resume=True, log=lambda message: None)]
    return train_together(
        [config for config, _ in job],
        [run for _, run in job],
        resume=True,
        log=lambda message: None,
    )


def sweep(
    base: TrainConfig,
    agents,
    seeds,
    out,
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    log=print,
    seeds_together: int = 1,
) -> list:
    """Train every (agent, seed); returns one `{"run", "ok", "summary" | "error"}` per run.
    `seeds_together` > 1 (`--library jax` only): up to that many seeds of an agent per job."""
    if workers < 1:
        raise ExperimentError(f"workers must be at least 1, got {workers}")
    if seeds_together < 1:
        raise ExperimentError(f"seeds together must be at least 1, got {seeds_together}")
    if seeds_together > 1 and base.library != "jax":
        raise ExperimentError(
            "--seeds-together needs --library jax (one jitted loop for "
            f"several seeds), not {base.library}"
        )
    jobs = together(sweep_jobs(base, agents, seeds, Path(out)), seeds_together)
    Path(out).mkdir(parents=True, exist_ok=True)
    log(
        f"sweep: {sum(map(len, jobs))} runs ({', '.join(agents)} x seeds "
        f"{', '.join(map(str, seeds))}) into {out}, backend {backend}"
        + (f", up to {seeds_together} seeds per process" if seeds_together > 1 else "")
    )
    for warning in warnings_for(jobs[0][0][0].resolved()):  # the workers' logs are silent
        log(f"sweep: warning: {warning}")
    if backend == "local":
        return _sweep_local(jobs, workers, log)
    if backend == "ray":
        return _sweep_ray(jobs, ray_address, log)
    raise ExperimentError(f"unknown backend {backend!r}: local or ray")


def _sweep_local(jobs: list, workers: int, log) -> list:
    results = []
    context = multiprocessing.get_context("spawn")  # no forked torch/numba state in workers
    workers = min(workers, len(jobs))
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_setaffinity") else []
    free_cpus = context.Queue()  # one item per worker: its CPU, or None (not pinned)
    for k in range(workers):
        free_cpus.put(cpus[k] if len(cpus) >= workers else None)
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_start_worker,
        initargs=(free_cpus, os.getpid()),
    ) as pool:
        futures = {pool.submit(run_job, job): job for job in jobs}
        for future in as_completed(futures):
            try:
                results += _finished(futures[future], future.result(), log)
            except Exception as error:  # noqa: BLE001 - one failed job must not stop the sweep
                results += _failed(futures[future], error, log)
    return results


def _start_worker(free_cpus, sweep: int) -> None:
    """Worker initializer: pin to a free CPU, and end with the sweep that started it."""
    _pin_to_a_free_cpu(free_cpus)
    threading.Thread(target=_exit_with, args=(sweep,), daemon=True).start()


def _pin_to_a_free_cpu(free_cpus) -> None:
    """Take the next item of `free_cpus` and, if it is a CPU, run on it alone. A process that
    the scheduler moves between cores loses its caches; the jitted loop runs much slower so,
    and two workers on two cores were moved about."""
    cpu = free_cpus.get(timeout=60)
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})


def _exit_with(sweep: int, every: float = 2.0) -> None:
    """End this worker once the sweep process is gone (killed, or its terminal closed).
    Otherwise an orphaned worker trains on, and the next `dlreward sweep` over the same folder
    resumes the same run in a second process beside it. A run loses at most what it trained
    since its last checkpoint, which is written whole or not at all."""
    while os.getppid() == sweep:
        time.sleep(every)
    os._exit(143)  # as SIGTERM would: no cleanup that could write half a file


def _sweep_ray(jobs: list, ray_address: str | None, log) -> list:
    try:
        import ray
    except ImportError:
        raise ExperimentError(
            "--backend ray needs Ray, which is not installed: "
            "pip install 'dlreward[ray]' (or use --backend local)"
        ) from None
    ray.init(address=ray_address, ignore_reinit_error=True)
    remote_job = ray.remote(num_cpus=1)(run_job)
    pending = {remote_job.remote(job): job for job in jobs}
    results = []
    while pending:
        (reference,), _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(reference)
        try:
            results += _finished(job, ray.get(reference), log)
        except Exception as error:  # noqa: BLE001 - Ray re-raises the job's exception
            results += _failed(job, error, log)
    return results


def _finished(job: list, summaries: list, log) -> list:
    results = []
    for (_, run), summary in zip(job, summaries, strict=True):
        log(f"{run}: {summary['steps']} steps, {summary['steps_per_second']} steps/s")
        results.append({"run": str(run), "ok": True, "summary": summary})
    return results


def _failed(job: list, error: Exception, log) -> list:
    for _, run in job:
        log(f"{run}: FAILED: {type(error).__name__}: {error}")
    return [
        {"run": str(run), "ok": False, "error": f"{type(error).__name__}: {error}"}
        for _, run in job
    ]
