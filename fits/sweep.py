"""Sweeps: one task over many points, each stored as it finishes; resumable; local or a cluster.

``sweep(task, points, store=...)`` runs a task (:mod:`fits.tasks`) at every point not yet in the
store (:mod:`fits.store`) and writes each row the moment its point finishes. Rerunning the same
call skips what is stored; a run that is killed loses only the points in flight; points whose
task stated a failure are stored with their reason and rerun only with ``retry_failed=True``.

Executors. By default a pool of local worker processes (``workers=N``); they live for the whole
sweep, so each compiles or loads the numba kernels once and keeps them warm. Any
``concurrent.futures.Executor`` may be passed instead, or a Dask distributed ``Client`` to run
on a cluster (``pip install "fiberdrop[cluster]"``). Both go through one loop, submit and then
as_completed, modelled on ``distributed.Client.submit``/``as_completed``; only the process
calling :func:`sweep` writes the store.

Interrupts. Ctrl-C (SIGINT) stops the sweep: points not yet started are cancelled, the worker
processes of the default pool are ended (their points are in flight and are lost), the store
keeps every row already written, and :class:`SweepInterrupted` (a KeyboardInterrupt) carries
the summary. A SIGINT that arrives while a row is being written takes effect after the commit.
"""

import concurrent.futures
import contextlib
import json
import multiprocessing
import os
import platform
import signal
import sys
import threading
import time
import traceback
from dataclasses import dataclass

import numpy as np

from .provenance import machine, package_version
from .store import Store, now, point_key
from .tasks import get_task

#: Row columns of a stored point, before its inputs' and outputs' own columns.
BASE_COLUMNS = ("task", "value", "uncertainty", "status", "reason", "wall_time", "version",
                "host", "pid", "started", "finished", "stored", "attempts", "run", "key")


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep did.

    Attributes
    ----------
    task, store : str
    requested : int
        Distinct points asked for (repeats in ``points`` count once).
    skipped : int
        Of those, already in the store and not run again.
    ran : int
        Submitted to the executor by this call.
    stored : int
        Rows this call wrote.
    lost : int
        Submitted but not stored: in flight at an interrupt, or lost with a worker.
    ok, failed : int
        Of the requested points, how many the store now holds with status "ok", and with any
        other status; ``requested - ok - failed`` are not in the store.
    interrupted : bool
    message : str
        What went wrong outside the task (a worker that died, ...), empty when nothing did.
    wall_time : float
        Seconds this call took [s].
    run : int or None
        The id of this sweep in the store's runs table (None when nothing needed running).
    """

    task: str
    store: str
    requested: int
    skipped: int
    ran: int
    stored: int
    lost: int
    ok: int
    failed: int
    interrupted: bool
    message: str
    wall_time: float
    run: int = None


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a sweep; ``summary`` says what the store holds."""

    def __init__(self, summary):
        super().__init__(f"sweep interrupted: {summary.ok + summary.failed} of "
                         f"{summary.requested} points stored")
        self.summary = summary


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _outcome(out):
    """The stored fields of a task's return value; raises TypeError/ValueError when malformed."""
    if not isinstance(out, dict) or not isinstance(out.get("status"), str):
        raise TypeError(f"a task must return a dict with a str 'status', got {out!r:.200}")
    row = {"status": out["status"], "reason": str(out.get("reason", ""))}
    for name in ("value", "uncertainty"):
        v = out.get(name)
        row[name] = None if v is None else float(v)
    outputs = _plain({k: v for k, v in out.items()
                      if k not in ("status", "reason", "value", "uncertainty")})
    json.dumps(outputs, allow_nan=True)
    row["outputs"] = outputs
    return row


def run_point(function, point):
    """Run one point in a worker: the task's outcome with timing and provenance.

    Never raises for the task: an exception becomes status "error" with its type and message
    as the reason and the traceback's tail in the outputs.
    """
    started, t0 = now(), time.perf_counter()
    try:
        row = _outcome(function(dict(point)))
    except Exception as exc:
        row = {"status": "error", "value": None, "uncertainty": None,
               "reason": f"{type(exc).__name__}: {exc}",
               "outputs": {"traceback": traceback.format_exc(limit=-4)}}
    row.update(wall_time=time.perf_counter() - t0, started=started, finished=now(),
               version=package_version(), host=platform.node(), pid=os.getpid())
    return row


#: How often a local worker checks that the sweeping process is still there [s].
OWNER_POLL = 1.0


def _worker_init(owner, blas_threads=None):
    """Set up a local worker: the sweeping process alone answers Ctrl-C (a terminal sends it
    to the whole group), the worker ends itself when that process is gone (killed, even by
    SIGKILL), instead of computing a point nobody will store, and its BLAS uses at most
    ``blas_threads`` threads (_limit_blas)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_owner, args=(owner,), daemon=True,
                     name="fiberdrop-owner-watch").start()
    if blas_threads is not None:
        _limit_blas(blas_threads)


def _limit_blas(threads):
    """At most ``threads`` threads in each BLAS this process has loaded (numpy's and scipy's
    OpenBLAS are two libraries, each starting one thread per core). With as many workers as
    cores, each worker's BLAS threads took the other workers' cores: measured on this 2-core
    machine in a 2-worker map at stop 36, each worker had two BLAS threads that had used
    0.17 and 0.19 of its main thread's CPU time. scipy's linear algebra is imported first so
    that its library is loaded, and limited, too."""
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=int(threads), user_api="blas")


def _owner_gone(owner):
    try:
        os.kill(owner, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:  # Linux: a killed owner not yet reaped is a zombie, and still answers os.kill
        with open(f"/proc/{owner}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def _watch_owner(owner):
    while not _owner_gone(owner):
        time.sleep(OWNER_POLL)
    os._exit(1)


class _Local:
    """A concurrent.futures executor; ``owned`` when the sweep made it (then it may end it)."""

    def __init__(self, executor, owned, workers):
        self.executor, self.owned, self.workers = executor, owned, workers
        self.name = f"local processes x {workers}" if owned else type(executor).__name__

    def submit(self, function, *args):
        return self.executor.submit(function, *args)

    def as_completed(self, futures):
        return concurrent.futures.as_completed(futures)

    def abort(self, futures):
        for f in futures:
            f.cancel()
        if self.owned:
            self.executor.shutdown(wait=False, cancel_futures=True)
            terminate = getattr(self.executor, "terminate_workers", None)  # Python >= 3.14
            if terminate is not None:
                terminate()
            else:  # before 3.14 the pool's processes are only reachable privately
                for proc in list((self.executor._processes or {}).values()):
                    proc.terminate()

    def close(self):
        if self.owned:
            self.executor.shutdown(wait=True)


class _Dask:
    """A dask.distributed Client: the caller's cluster; the sweep never closes it."""

    def __init__(self, client):
        self.client = client
        self.workers = len(client.nthreads())
        self.name = f"dask {client.scheduler.address}"

    def submit(self, function, *args):
        return self.client.submit(function, *args, pure=False)

    def as_completed(self, futures):
        from distributed import as_completed

        return as_completed(list(futures))

    def abort(self, futures):
        self.client.cancel(list(futures))

    def close(self):
        pass


def _is_dask_client(executor):
    return type(executor).__module__.split(".")[0] == "distributed" and \
        hasattr(executor, "submit")


def _cpus():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _check_where(executor, workers):
    """Raise ValueError for an executor/workers request the sweep cannot follow."""
    if executor is not None and workers is not None:
        raise ValueError("give workers or executor, not both")
    if executor is not None and not _is_dask_client(executor) and \
            not isinstance(executor, concurrent.futures.Executor):
        raise ValueError(f"executor must be a concurrent.futures.Executor or a dask "
                         f"distributed Client, got {type(executor).__name__}")
    if workers is not None and (isinstance(workers, bool) or
                                not isinstance(workers, (int, np.integer)) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")


def _executor(executor, workers, todo):
    if executor is not None:
        if _is_dask_client(executor):
            return _Dask(executor)
        return _Local(executor, False, getattr(executor, "_max_workers", None))
    cpus = _cpus()
    workers = int(min(cpus if workers is None else workers, todo))
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    # the cores shared out among the workers: each worker's BLAS gets its share
    blas_threads = max(1, cpus // workers)
    pool = concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context(method),
        initializer=_worker_init, initargs=(os.getpid(), blas_threads))
    return _Local(pool, True, workers)


@contextlib.contextmanager
def _after_commit():
    """Hold a SIGINT that arrives inside the block until the block is done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, None)
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt


def _progress_bar(total, initial, progress):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="pt", file=sys.stderr, dynamic_ncols=True,
                disable=not (progress and sys.stderr.isatty()))


def sweep(task, points, *, store, executor=None, workers=None, progress=True,
          retry_failed=False):
    """Run ``task`` at every point not yet stored in ``store``; store each as it finishes.

    Parameters
    ----------
    task : str, fits.tasks.Task or callable
        A registered task name ("barrel", "solve", "detach", "sleep"; :data:`fits.tasks.TASKS`),
        a Task, or a module-level function point -> outputs (:mod:`fits.tasks` says what it
        returns).
    points : iterable of dict
        The inputs of each point. Defaults of the task are filled in; a point's identity is
        its task's name and its keyed inputs (:func:`fits.store.point_key`).
    store : str or os.PathLike
        The SQLite file; created when missing.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Where to run; default a pool of local worker processes.
    workers : int, optional
        Size of the default pool (default: the CPUs this process may use). Not with
        ``executor``.
    progress : bool
        Show a tqdm progress bar when stderr is a terminal.
    retry_failed : bool
        Run again the points stored with a status other than "ok".

    Returns
    -------
    SweepSummary

    Raises
    ------
    ValueError
        Naming the input, for a bad point (checked before anything runs), task, executor or
        workers.
    NotImplementedError
        When the task cannot run in this installation.
    SweepInterrupted
        On Ctrl-C, after cancelling what had not started; it carries the summary.
    """
    t0 = time.perf_counter()
    spec = get_task(task)
    _check_where(executor, workers)
    wanted = {}
    for i, point in enumerate(points):
        try:
            prepared = spec.prepare(point)
        except ValueError as exc:
            raise ValueError(f"point {i}: {exc}") from None
        wanted.setdefault(point_key(spec.name, prepared, spec.unkeyed), prepared)
    if spec.available is not None:
        spec.available()
    path = os.fspath(store)
    with Store(path) as db:
        stored = db.statuses(spec.name)
        todo = {k: p for k, p in wanted.items()
                if k not in stored or (retry_failed and stored[k] != "ok")}
        skipped = len(wanted) - len(todo)
        written = lost = 0
        interrupted, message, run = False, "", None
        if todo:
            pool = _executor(executor, workers, len(todo))
            run = db.start_run(spec.name, len(wanted), skipped, pool.name, pool.workers,
                               {"version": package_version(), **machine()})
            written, lost, interrupted, message = _drive(pool, spec, todo, db, run, skipped,
                                                         progress)
            db.finish_run(run, time.perf_counter() - t0, written, lost, interrupted, message)
        final = db.statuses(spec.name)
    ok = sum(final.get(k) == "ok" for k in wanted)
    failed = sum(k in final and final[k] != "ok" for k in wanted)
    summary = SweepSummary(spec.name, path, len(wanted), skipped, len(todo), written, lost, ok,
                           failed, interrupted, message, time.perf_counter() - t0, run)
    if interrupted:
        raise SweepInterrupted(summary)
    return summary


def _drive(pool, spec, todo, db, run, skipped, progress):
    """Submit every point, store each as it completes: (written, lost, interrupted, message)."""
    written = lost = 0
    problems = []
    futures = {}
    bar = _progress_bar(skipped + len(todo), skipped, progress)
    try:
        for key, point in todo.items():
            futures[pool.submit(run_point, spec.function, point)] = (key, point)
        for future in pool.as_completed(futures):
            key, point = futures.pop(future)
            try:
                row = future.result()
            except Exception as exc:  # the executor's failure, not the task's: not stored
                lost += 1
                problems.append(f"{type(exc).__name__}: {exc}")
                continue
            with _after_commit():
                written += db.write(key, spec.name, point, row, run)
            bar.update(1)
    except KeyboardInterrupt:
        pool.abort(list(futures))
        return written, lost + len(futures), True, "interrupted (Ctrl-C)"
    except BaseException:
        pool.abort(list(futures))
        raise
    finally:
        bar.close()
    pool.close()
    message = ""
    if problems:
        message = (f"{lost} point(s) not stored because the executor failed "
                   f"(first: {problems[0]}); rerun to compute them")
    return written, lost, False, message


def load(store, task=None):
    """The stored points as a DataFrame: one row per point, inputs and outputs as columns.

    Parameters
    ----------
    store : str or os.PathLike
        An existing sweep store.
    task : str, optional
        Only this task's points.

    Returns
    -------
    pandas.DataFrame
        Columns: task, the inputs, value, uncertainty, status, reason, the outputs, then
        wall_time [s], version, host, pid, started, finished, stored, attempts, run, key. An
        input whose name is one of these gets the prefix "input.", an output whose name is
        one of these or an input's the prefix "output." (the "solve" task's output.method is
        the method used, its input method the one asked for).

    Raises
    ------
    ValueError
        When ``store`` is missing or not a sweep store.
    """
    import pandas as pd

    with Store(store, create=False) as db:
        rows = db.points(task)
    records = []
    for row in rows:
        rec = {"task": row["task"]}
        for prefix, fields in (("input.", row["inputs"]), ("output.", row["outputs"])):
            for name, value in fields.items():
                rec[f"{prefix}{name}" if name in BASE_COLUMNS or name in rec else name] = value
            if prefix == "input.":
                rec.update({k: row[k] for k in ("value", "uncertainty", "status", "reason")})
        rec.update({k: row[k] for k in BASE_COLUMNS[5:]})
        records.append(rec)
    if not records:
        return pd.DataFrame(columns=list(BASE_COLUMNS))
    return pd.DataFrame(records)


def load_runs(store):
    """The sweeps recorded in ``store`` as a DataFrame, provenance fields as columns."""
    import pandas as pd

    with Store(store, create=False) as db:
        runs = db.runs()
    return pd.DataFrame([{**{k: v for k, v in r.items() if k != "provenance"},
                          **r["provenance"]} for r in runs])
