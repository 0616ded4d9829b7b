"""Run a sweep: plan the runs not yet in the results file, execute them in batches, append
each batch's rows as it finishes (default batches are about a second of work: a single
10 s run on the python backend, some twenty on the native one; so an interrupted sweep
loses about a second per worker).

Executors are generators of finished batches (lists of rows), so the sweep loop is the
same for all of them:

* :func:`iter_local` — a plain loop in this process (no dask; debugging, tests, baseline);
* :func:`iter_dask` — one task per batch on a dask.distributed cluster, results taken
  with ``as_completed`` in the order they finish. A Python run is CPU-bound and holds the
  GIL, so a local cluster is made of single-threaded worker *processes*.

A task that dies outside :func:`.run.run_one` (a worker lost repeatedly, a serialisation
error) still yields one failed row per run of its batch, with the executor's reason.
"""
from __future__ import annotations

import logging
import math
import os
import signal
import sys
import threading
from contextlib import closing, contextmanager
from dataclasses import dataclass
from typing import Any

from tqdm import tqdm

from ..control import CONTROLLERS
from .box import Box
from .results import open_for_append
from .run import BACKENDS, RunSpec, failed_row, run_batch
from .sampling import check_seed, draw

#: Cost of one control step (s) by backend, measured on the 2-core reference machine
#: (python: ~1.5 s per 10 s run at 1 ms; fmu: ~0.5 s; native: ~50 ms); used only to size
#: batches.
SECONDS_PER_STEP = {"python": 150e-6, "fmu": 50e-6, "native": 5e-6}
#: A batch long enough that per-task overhead (a few ms) is < 1 % of it, short enough that
#: progress stays live and an interruption loses little.
TARGET_BATCH_SECONDS = 1.0


def default_batch_size(n_runs: int, n_workers: int, steps_per_run: int, backend: str = "python") -> int:
    """Runs per task: about :data:`TARGET_BATCH_SECONDS` of work on ``backend``, yet at
    least 4 tasks per worker so that the last tasks do not leave workers idle."""
    by_time = max(1, int(TARGET_BATCH_SECONDS / (SECONDS_PER_STEP[backend] * steps_per_run)))
    by_balance = max(1, n_runs // (4 * max(1, n_workers)))
    return min(by_time, by_balance)


def iter_local(batches):
    """Run the batches one after the other in this process, yielding each run's row as it
    finishes (an interruption loses only the run in progress)."""
    for batch in batches:
        for spec in batch:
            yield run_batch([spec])


def iter_dask(batches, client):
    """Run one task per batch on ``client``'s cluster; yield row lists as tasks finish."""
    from distributed import as_completed

    futures = client.map(run_batch, batches, pure=False)
    batch_of = {f.key: b for f, b in zip(futures, batches)}
    try:
        for fut in as_completed(futures):
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - recorded per run, never fatal
                rows = [failed_row(s, f"executor: {type(exc).__name__}: {exc}") for s in batch_of[fut.key]]
            fut.release()
            yield rows
    finally:
        client.cancel(futures)


@contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A client on the cluster at ``scheduler``, or on a new LocalCluster of ``workers``
    single-threaded processes (default: one per core), closed on exit."""
    from distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    # No dashboard: it needs bokeh and a free port, and a sweep has a progress bar.
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@dataclass
class SweepStats:
    """What a sweep call did."""

    planned: int  # runs asked for: samples × controllers
    skipped: int  # already in the results file
    ran: int  # run now (rows appended)
    failed: int  # of ``ran``, failed
    workers: int  # task slots (worker threads) used; 0 = in-process loop
    batch_size: int
    backup: str | None = None  # where force_new moved an earlier experiment's file


def check_controllers(controllers, backend: str = "python") -> tuple[str, ...]:
    """Validated, duplicate-free controller names (on the native backend: laws with a C FMU)."""
    names = tuple(controllers)
    if not names:
        raise ValueError("no controllers given")
    for n in names:
        if n not in CONTROLLERS:
            raise ValueError(f"unknown controller {n!r}; choose from {', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"controller given twice in {','.join(names)}")
    if backend == "native":
        from ..control.registry import REGISTRY

        native = [n for n, law in REGISTRY.items() if law.native_model]
        missing = [n for n in names if n not in native]
        if missing:
            raise ValueError(f"the native backend has no C FMU of {', '.join(missing)}; "
                             f"choose from {', '.join(native)}")
    return names


def sweep(box: Box, samples: int, seed: int, controllers, out, *, backend: str = "python",
          duration: float = 10.0, period: float = 1e-3, workers: int | None = None,
          scheduler: str | None = None, batch_size: int | None = None, force_new: bool = False,
          progress: bool = True, on_start=None) -> SweepStats:
    """Run samples 0..samples−1 of ``box`` for each controller and append the rows to ``out``.

    Runs already in ``out`` are skipped (resume). ``workers=0`` runs in this process;
    otherwise on the dask cluster at ``scheduler``, or on a new LocalCluster of
    ``workers`` processes (default: one per core). ``duration`` and ``period`` in s.
    ``out`` is locked for the whole sweep (:class:`.results.ResultsLocked` if another
    sweep holds it); ``on_start(stats)``, if given, is called once it is, before any run. An interruption (KeyboardInterrupt, or a subclass of it raised by a
    signal handler) propagates with the rows finished so far written and the
    :class:`SweepStats` so far as the exception's ``stats`` attribute.
    """
    controllers = check_controllers(controllers, backend)
    seed = check_seed(seed)
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if not (math.isfinite(duration) and math.isfinite(period) and 0 < period <= duration):
        raise ValueError(f"need 0 < period <= duration, both finite, got {period!r} s and {duration!r} s")
    if workers is not None and workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    if scheduler and workers is not None:
        raise ValueError("give either a scheduler address or a number of local workers, not both")
    if batch_size is not None and batch_size < 1:
        raise ValueError(f"batch size must be >= 1, got {batch_size}")

    experiment: dict[str, Any] = {"seed": seed, "box_hash": box.digest(), "duration_s": float(duration), "period_s": float(period)}
    writer, done = open_for_append(out, experiment, force_new)
    with writer:
        specs = [RunSpec(draw(box, seed, i), c, backend, seed, experiment["box_hash"], float(duration), float(period))
                 for i in range(samples) for c in controllers]
        todo = [s for s in specs if s.key() not in done]
        stats = SweepStats(planned=len(specs), skipped=len(specs) - len(todo), ran=0, failed=0, workers=0,
                           batch_size=0, backup=str(writer.backup) if writer.backup else None)
        if on_start is not None:
            on_start(stats)
        if not todo:
            return stats
        try:
            _run_todo(todo, stats, writer, workers, scheduler, batch_size, duration, period, progress)
        except KeyboardInterrupt as exc:
            exc.stats = stats  # type: ignore[attr-defined]  # read by the CLI's interrupt message
            raise
    return stats


def _run_todo(todo, stats, writer, workers, scheduler, batch_size, duration, period, progress) -> None:
    """Execute ``todo`` in batches, appending each finished batch's rows; updates ``stats``."""
    guard = _RowGuard()
    guard.install()
    try:
        _run_batches(todo, stats, writer, workers, scheduler, batch_size, duration, period, progress, guard)
    finally:
        guard.uninstall()


def _run_batches(todo, stats, writer, workers, scheduler, batch_size, duration, period, progress, guard) -> None:
    with _executor(workers, scheduler) as (n_workers, run):
        k = batch_size or default_batch_size(len(todo), n_workers or 1, round(duration / period), todo[0].backend)
        stats.workers, stats.batch_size = n_workers, k
        batches = [todo[i:i + k] for i in range(0, len(todo), k)]
        with tqdm(total=len(todo), unit="run", disable=not progress, file=sys.stderr) as bar, \
                closing(run(batches)) as finished:
            for rows in finished:
                for row in rows:
                    with guard:  # an interruption comes between two rows, never inside one
                        writer.append(row)
                        stats.ran += 1
                        stats.failed += bool(row["failed"])
                bar.update(len(rows))
                bar.set_postfix(failed=stats.failed, refresh=False)


class _RowGuard:
    """While a row is being appended and counted (``with guard:``), SIGINT and SIGTERM are
    held back and their handlers run right after it; at any other time (waiting for a
    batch) they act at once. So an interrupted sweep's file and counts always agree."""

    def __init__(self):
        self.busy = False
        self.pending: list = []
        self._previous = {}

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            handler = signal.getsignal(sig)
            if callable(handler):
                self._previous[sig] = handler
                signal.signal(sig, self._handle)

    def uninstall(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum, frame):
        if self.busy:
            self.pending.append(signum)
        else:
            self._previous[signum](signum, frame)

    def __enter__(self):
        self.busy = True
        return self

    def __exit__(self, *exc):
        self.busy = False
        while self.pending:
            signum = self.pending.pop(0)
            self._previous[signum](signum, None)


@contextmanager
def _executor(workers, scheduler):
    """(number of workers, batches → finished row lists)."""
    if workers == 0 and not scheduler:
        yield 0, iter_local
        return
    with dask_client(workers, scheduler) as client:
        # Task slots: a worker of an existing cluster may run several threads.
        n = sum(client.nthreads().values()) or 1
        yield n, lambda batches: iter_dask(batches, client)
