"""The sweep store: one SQLite file, one row per finished point, committed as each finishes.

Modelled on Optuna's RDB storage (one file, one row per trial with its state, resumable after a
crash). Only the process running :func:`fits.sweep` writes; workers (local processes or a Dask
cluster) return their rows to it, so the file never has to be reachable from a worker.

Durability. The file is in WAL mode with ``synchronous=FULL``: a point's row is one
transaction, fsynced to the write-ahead log before :meth:`Store.write` returns. A writer killed
at any instant (SIGKILL, power loss) leaves the file consistent: an unfinished transaction is
rolled back when the file is next opened, so at most the row being written is lost, and it is
computed again on the next run. WAL lets a report read the file while a sweep writes it. WAL
needs shared memory between the processes that open the file, so keep the store on a local
disk of the machine that runs the sweep, not on a network file system.

Identity. A point is its task's name and its inputs, written as canonical JSON
(:func:`point_key`): keys sorted, integers and floats alike as floats rounded to 12
significant digits (so 30, 30.0 and 30.000000000000004 are the same point), -0.0 as 0.0.
Inputs a task declares unkeyed (time budgets such as ``max_time``) are stored with the point
but are not part of its identity.

A finished row is never changed: a row whose status is "ok" is final, and a write of the same
key is ignored. A row with any other status (the task's stated failure, or "error" when it
raised) is replaced only by a rerun the caller asked for (``retry_failed``), which counts
``attempts``.
"""

import json
import math
import numbers
import os
import sqlite3
from datetime import datetime, timezone

SCHEMA_VERSION = "1"

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    task TEXT NOT NULL,
    started TEXT NOT NULL,
    finished TEXT,
    wall_time REAL,
    requested INTEGER NOT NULL,
    skipped INTEGER NOT NULL,
    stored INTEGER,
    lost INTEGER,
    interrupted INTEGER,
    message TEXT,
    executor TEXT NOT NULL,
    workers INTEGER,
    provenance TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS points (
    key TEXT PRIMARY KEY,
    task TEXT NOT NULL,
    inputs TEXT NOT NULL,
    status TEXT NOT NULL,
    value REAL,
    uncertainty REAL,
    reason TEXT NOT NULL,
    outputs TEXT NOT NULL,
    wall_time REAL,
    version TEXT,
    host TEXT,
    pid INTEGER,
    started TEXT,
    finished TEXT,
    stored TEXT NOT NULL,
    attempts INTEGER NOT NULL,
    run INTEGER REFERENCES runs(id)
);
CREATE INDEX IF NOT EXISTS points_task ON points(task);
"""

#: Seconds a writer waits for another process's lock before giving up.
BUSY_TIMEOUT = 60.0

#: Significant digits a float input keeps in a point's identity.
KEY_DIGITS = 12


def now():
    """The current time as an ISO 8601 string in UTC, to the microsecond."""
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def canonical(value, name="point"):
    """A point's input as plain JSON values: floats (ints too), bools, strings, None, lists.

    Raises
    ------
    ValueError
        Naming the input, for NaN or infinite numbers and for values JSON cannot hold.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if hasattr(value, "item") and getattr(value, "shape", None) == ():  # numpy scalars
        return canonical(value.item(), name)
    if isinstance(value, numbers.Real):
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"{name} must be finite, got {x}")
        return x + 0.0  # -0.0 -> 0.0
    if isinstance(value, (list, tuple)):
        return [canonical(v, f"{name}[{i}]") for i, v in enumerate(value)]
    raise ValueError(f"{name} must be a number, bool, string, None or a list of them, "
                     f"got {type(value).__name__}")


def _rounded(value):
    if isinstance(value, float):
        return float(f"{value:.{KEY_DIGITS}g}") + 0.0
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return value


def point_key(task, point, unkeyed=()):
    """The canonical identity of ``point`` (a dict of canonical inputs) under ``task``: a str."""
    inputs = {k: _rounded(v) for k, v in point.items() if k not in unkeyed}
    return json.dumps({"task": task, "inputs": inputs}, sort_keys=True, separators=(",", ":"))


def _json(value):
    """JSON text of a row's outputs; NaN and infinities are written as null."""
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(value), sort_keys=True, allow_nan=False)


def _real(value):
    if value is None:
        return None
    x = float(value)
    return x if math.isfinite(x) else None


class Store:
    """An open sweep store (a context manager; :meth:`close` when done).

    Parameters
    ----------
    path : str or os.PathLike
        The SQLite file.
    create : bool
        Create the file and its tables when missing (the sweep does); when False, a missing
        file or one that is not a fiberdrop store raises ValueError (readers do).
    """

    def __init__(self, path, create=True):
        self.path = os.fspath(path)
        if not create and not os.path.isfile(self.path):
            raise ValueError(f"store: no such file {self.path!r}")
        try:
            # autocommit: every statement is its own transaction, so a row is committed
            # (and, with synchronous=FULL, fsynced) by the statement that writes it
            self.conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT, isolation_level=None)
            if create:
                self.conn.execute("PRAGMA journal_mode=WAL")  # persistent in the file
                self.conn.execute("PRAGMA synchronous=FULL")
                self.conn.executescript(_SCHEMA)
                self.conn.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)",
                                  (SCHEMA_VERSION,))
            found = self.conn.execute("SELECT value FROM meta WHERE name = 'schema'").fetchone()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"store: {self.path!r} is not a fiberdrop sweep store ({exc})") \
                from None
        if found is None or found[0] != SCHEMA_VERSION:
            raise ValueError(f"store: {self.path!r} has schema {found and found[0]!r}, this "
                             f"version reads {SCHEMA_VERSION!r}")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        self.conn.close()

    def statuses(self, task):
        """{key: status} of every stored point of ``task``."""
        cur = self.conn.execute("SELECT key, status FROM points WHERE task = ?", (task,))
        return dict(cur.fetchall())

    def write(self, key, task, point, row, run=None):
        """Store one finished point in its own transaction; returns whether a row was written.

        Parameters
        ----------
        key : str
            :func:`point_key` of the point.
        task : str
        point : dict
            The inputs as run.
        row : dict
            From the worker: status, value, uncertainty, reason, outputs (dict), wall_time,
            version, host, pid, started, finished.
        run : int or None
            The :meth:`start_run` id.

        A key already stored as "ok" is left as it is (returns False); any other stored row of
        the key is replaced and its ``attempts`` counted up.
        """
        values = (key, task, json.dumps(point, sort_keys=True), str(row["status"]),
                  _real(row.get("value")), _real(row.get("uncertainty")),
                  str(row.get("reason", "")), _json(row.get("outputs", {})),
                  _real(row.get("wall_time")), row.get("version"), row.get("host"),
                  row.get("pid"), row.get("started"), row.get("finished"), now(), run)
        cur = self.conn.execute(
            "INSERT INTO points (key, task, inputs, status, value, uncertainty, reason, "
            "outputs, wall_time, version, host, pid, started, finished, stored, attempts, run) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 1, ?) "
            "ON CONFLICT(key) DO UPDATE SET inputs = excluded.inputs, "
            "status = excluded.status, value = excluded.value, "
            "uncertainty = excluded.uncertainty, reason = excluded.reason, "
            "outputs = excluded.outputs, wall_time = excluded.wall_time, "
            "version = excluded.version, host = excluded.host, pid = excluded.pid, "
            "started = excluded.started, finished = excluded.finished, "
            "stored = excluded.stored, attempts = points.attempts + 1, run = excluded.run "
            "WHERE points.status != 'ok'", values)
        return cur.rowcount == 1

    def start_run(self, task, requested, skipped, executor, workers, provenance):
        """Record the start of a sweep; returns its id."""
        cur = self.conn.execute(
            "INSERT INTO runs (task, started, requested, skipped, executor, workers, "
            "provenance) VALUES (?, ?, ?, ?, ?, ?, ?)",
            (task, now(), requested, skipped, executor, workers, json.dumps(provenance)))
        return cur.lastrowid

    def finish_run(self, run, wall_time, stored, lost, interrupted, message):
        """Record how a sweep ended."""
        self.conn.execute(
            "UPDATE runs SET finished = ?, wall_time = ?, stored = ?, lost = ?, "
            "interrupted = ?, message = ? WHERE id = ?",
            (now(), wall_time, stored, lost, int(interrupted), message, run))

    def points(self, task=None):
        """Stored point rows as dicts (inputs and outputs decoded), in storing order."""
        query = "SELECT * FROM points" + (" WHERE task = ?" if task else "") + " ORDER BY rowid"
        cur = self.conn.execute(query, (task,) if task else ())
        names = [d[0] for d in cur.description]
        rows = []
        for values in cur.fetchall():
            row = dict(zip(names, values))
            row["inputs"] = json.loads(row["inputs"])
            row["outputs"] = json.loads(row["outputs"])
            rows.append(row)
        return rows

    def runs(self):
        """The sweeps recorded in the store, oldest first, provenance decoded."""
        cur = self.conn.execute("SELECT * FROM runs ORDER BY id")
        names = [d[0] for d in cur.description]
        out = []
        for values in cur.fetchall():
            row = dict(zip(names, values))
            row["provenance"] = json.loads(row["provenance"])
            out.append(row)
        return out
