"""Running a study on Dask: the points left to compute -> worker processes -> records as they finish."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.jsonio import json_default
from flexarm_pin.errors import ConfigError
from flexarm_pin.studies.paper import MessageProgress
from flexarm_pin.studies.sweep.common import fmt_value, one_line
from flexarm_pin.studies.sweep.storage import POINTS_DIR, read_points, study_json, write_point
from flexarm_pin.studies.sweep.study import Point, Study
from flexarm_pin.studies.sweep.table import write_results
from flexarm_pin.studies.sweep.worker import run_point, warm_worker

WORKER_BASE_BYTES = 400e6  # interpreter, Pinocchio, numba, matplotlib of one worker


@dataclass(frozen=True)
class StudyReport:
    """What ``run_study`` did."""

    out_dir: Path
    total: int  # points of the study
    distinct: int  # distinct hashes among them
    reused: int  # distinct points already finished before this run (not recomputed)
    computed: int  # distinct points computed now
    failed: int  # points whose record says failed (invalid or diverged; now or before)
    errors: int  # points that raised anything else or lost their worker (retried by the next run)
    wall_time_s: float  # the whole call
    compute_time_s: float  # from the first point submitted to the last finished (workers ready and warm)
    table: Path
    plots: tuple[Path, ...]
    workers: int  # Dask workers used (0 if nothing was left to compute)


def estimate_worker_bytes(nv: int) -> float:
    """Memory one worker needs for points of ``nv`` joints: a Pinocchio Data (``model.DATA_BYTES_PER_NV3``) plus the process."""
    from flexarm_pin.model.arm import DATA_BYTES_PER_NV3

    return DATA_BYTES_PER_NV3 * float(nv) ** 3 + WORKER_BASE_BYTES


def default_workers(nv: int) -> int:
    """One worker per core, fewer if the Pinocchio Data of an ``nv``-joint arm would not fit in memory."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        import psutil

        available = psutil.virtual_memory().available
    except ImportError:
        return cores
    return max(1, min(cores, int(0.8 * available // estimate_worker_bytes(nv))))


def run_study(
    study: Study,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    retry_failed: bool = False,
    progress: MessageProgress | None = None,
) -> StudyReport:
    """Run every unfinished point of ``study`` on Dask and write the table and plots.

    Parameters
    ----------
    study : Study
    out_dir : path
        ``points/<hash>.json`` (one per finished point, written as soon as it is
        done), ``results.csv`` (and ``results.parquet`` with pyarrow),
        ``plots/*.png``, ``study.toml`` and ``study.json``.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); by default a
        ``LocalCluster`` of ``workers`` processes, one thread each.
    workers : int, optional
        Size of the local cluster; by default one per core, fewer if the arm's
        Pinocchio Data would not fit in memory (``default_workers``).
    retry_failed : bool
        Recompute the points recorded as failed.
    progress : callable (str) -> None, optional
        One line per finished point ("points done/total").

    Returns
    -------
    StudyReport

    Raises
    ------
    KeyboardInterrupt
        After writing what is finished (the table lists the rest as pending).
    """
    say = progress or (lambda line: None)
    start = time.perf_counter()
    out_dir = Path(out_dir)
    points = study.points()
    _check_outputs_and_workers(out_dir, workers)
    (out_dir / POINTS_DIR).mkdir(parents=True, exist_ok=True)
    if study.source:
        write_text_atomic(out_dir / "study.toml", study.source)
    write_text_atomic(out_dir / "study.json", json.dumps(study_json(study, points), indent=1, default=json_default) + "\n")

    records = read_points(out_dir)
    if retry_failed:
        records = {k: r for k, r in records.items() if r["status"] == "ok"}
    by_key: dict[str, Point] = {}
    for p in points:
        by_key.setdefault(p.key, p)
    reused = sum(1 for k in by_key if k in records)
    _record_invalid(out_dir, by_key, records)
    todo = [p for k, p in by_key.items() if k not in records]
    done = len(by_key) - len(todo)
    invalid = sum(1 for p in by_key.values() if p.spec is None)
    say(
        f"{study.name}: {len(points)} points ({len(by_key)} distinct): {reused} finished before, "
        f"{invalid} invalid, {len(todo)} to run"
    )
    n_workers, compute = 0, 0.0
    if todo:
        try:
            n_workers, compute = _execute(study, todo, records, out_dir, by_key, scheduler, workers, done, say)
        except KeyboardInterrupt:
            write_results(study, points, records, out_dir)  # what is finished; the rest "pending"
            raise
    table, plots = write_results(study, points, records, out_dir)
    status = [records.get(p.key, {}).get("status") for p in points]
    failed, errors = status.count("failed"), status.count("error")
    say(f"{study.name}: {status.count('ok')} ok, {failed} failed, {errors} errors (rerun to retry them); wrote {table}")
    wall = time.perf_counter() - start
    return StudyReport(
        out_dir, len(points), len(by_key), reused, len(todo), failed, errors, wall, compute, table, plots, n_workers
    )  # fmt: skip


def _check_outputs_and_workers(out_dir: Path, workers) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"output {out_dir} exists and is not a directory")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"--workers must be a positive integer, got {workers!r}")


def _record_invalid(out_dir: Path, by_key: dict[str, Point], records: dict) -> None:
    """Record the points whose scenario does not resolve as failed, without a worker."""
    for key, p in by_key.items():
        if key not in records and p.spec is None:
            records[key] = {"key": key, "status": "failed", "error": f"ValueError: {p.error}", "metrics": {}, "wall_time_s": 0.0}
            write_point(out_dir, p, records[key])


def _execute(study, todo, records, out_dir: Path, by_key, scheduler, workers, done, say) -> tuple[int, float]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as e:
        raise ConfigError("the sweep needs dask.distributed: pip install 'dask[distributed]'") from e
    import logging

    runs_dir = str((out_dir / "runs").resolve()) if study.save_runs else None
    total = len(by_key)
    cluster = client = None
    try:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as e:
                raise ConfigError(f"cannot connect to the Dask scheduler at {scheduler}: {e}") from e
        else:
            nv = max(p.spec.nv for p in todo)
            n = default_workers(nv) if workers is None else workers
            if n * estimate_worker_bytes(nv) > _total_memory():
                say(f"warning: {n} workers of a {nv}-joint arm need about {n * estimate_worker_bytes(nv) / 1e9:.1f} GB")
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
                memory_limit=max(_total_memory() / n, estimate_worker_bytes(nv)),
            )
            client = Client(cluster)
        try:
            client.wait_for_workers(1, timeout=60)
        except TimeoutError as e:
            raise ConfigError(f"no Dask worker joined {scheduler or 'the local cluster'} within 60 s") from e
        n_workers = len(client.run(warm_worker))
        where = f"scheduler {scheduler}" if scheduler else "local cluster"
        say(f"running {len(todo)} points on {n_workers} Dask workers ({where})")
        compute_start = time.perf_counter()
        futures = {}
        for p in todo:
            fut = client.submit(run_point, p.spec, runs_dir=runs_dir, key=f"flexarm-point-{p.key}", pure=False, retries=0)
            futures[fut] = p
        try:
            for fut in as_completed(futures):
                p = futures[fut]
                try:
                    record = fut.result()
                except Exception as e:  # the worker died (memory, crash) or the task was lost: retried next run
                    record = {"key": p.key, "status": "error", "error": f"{type(e).__name__}: {one_line(e)}", "metrics": {}}
                records[p.key] = record
                write_point(out_dir, p, record)
                done += 1
                what = "ok" if record["status"] == "ok" else f"{record['status'].upper()} ({record['error']})"
                values = ", ".join(f"{k} = {fmt_value(v)}" for k, v in p.values.items())
                say(f"[{done}/{total}] point {p.index} ({values}): {what}, {record.get('wall_time_s', 0.0):.1f} s")
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
        return n_workers, time.perf_counter() - compute_start
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _total_memory() -> float:
    try:
        import psutil

        return float(psutil.virtual_memory().total)
    except ImportError:
        return 8e9
