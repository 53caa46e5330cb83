"""Sweeps store each point once as it finishes, resume after a kill, and stop cleanly on Ctrl-C.

The store is read back here with plain sqlite3, not through fits, so the checks do not lean on
the code they check.
"""

import concurrent.futures
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

import barrel
from fits.cli import main
from fits.store import point_key
from fits.sweep import load, sweep
from fits.tasks import TASKS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GRID = [{"volume": v, "contact_angle": t} for v in (10.0, 100.0, 1000.0) for t in (20.0, 60.0)]


def rows(path):
    """Every stored point as {key: row dict}, straight from SQLite."""
    con = sqlite3.connect(path)
    con.row_factory = sqlite3.Row
    try:
        return {r["key"]: dict(r) for r in con.execute("SELECT * FROM points")}
    finally:
        con.close()


def test_barrel_sweep_stores_each_point_and_a_rerun_skips_them(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    first = sweep("barrel", GRID, store=store, workers=2, progress=False)
    assert (first.requested, first.ran, first.stored, first.ok, first.lost) == (6, 6, 6, 6, 0)
    stored = rows(store)
    assert len(stored) == 6
    for row in stored.values():
        point = json.loads(row["inputs"])
        exact = barrel.from_volume(point["volume"], point["contact_angle"])
        assert row["status"] == "ok" and row["value"] == exact.energy  # same closed form
        assert json.loads(row["outputs"])["n"] == exact.n
        assert row["wall_time"] > 0 and row["version"] and row["attempts"] == 1
    again = sweep("barrel", GRID + GRID[:2], store=store, workers=2, progress=False)
    assert (again.requested, again.skipped, again.ran, again.stored) == (6, 6, 0, 0)
    assert rows(store) == stored  # not a byte changed
    frame = load(store)
    assert len(frame) == 6 and {"volume", "contact_angle", "value", "n", "status"} <= set(frame)


def test_point_identity_is_canonical():
    task = TASKS["detach"]

    def key(**point):
        return point_key(task.name, task.prepare(point), task.unkeyed)

    same = key(contact_angle=30, bond=0.0044)
    assert key(contact_angle=30.0, bond=0.0044) == same
    assert key(contact_angle=np.float64(30.000000000000004), bond=0.0044) == same
    assert key(contact_angle=30.0, bond=0.0044, max_time=60.0) == same  # a budget, not identity
    assert key(contact_angle=30.0, bond=0.0044, tolerance=0.005) != same
    assert key(contact_angle=31.0, bond=0.0044) != same
    assert json.loads(same)["inputs"] == {"bond": 0.0044, "contact_angle": 30.0,
                                          "tolerance": 0.01}


CALLS = []


def flaky(point):
    """A test task: raises for index 1, states a failure for index 2 on its first call only."""
    CALLS.append(point["index"])
    if point["index"] == 1:
        raise RuntimeError("boom")
    if point["index"] == 2 and CALLS.count(2) == 1:
        return {"status": "failed", "reason": "not this time", "value": None}
    return {"status": "ok", "value": point["index"] * 2.0, "uncertainty": 0.1,
            "extra": np.arange(2)}


def test_failures_are_stored_with_their_reason_and_rerun_only_when_asked(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    points = [{"index": i} for i in range(4)]
    CALLS.clear()
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        s = sweep(flaky, points, store=store, executor=pool, progress=False)
        assert (s.ok, s.failed) == (2, 2)
        by_index = {json.loads(r["inputs"])["index"]: r for r in rows(store).values()}
        assert by_index[1]["status"] == "error" and by_index[1]["reason"] == "RuntimeError: boom"
        assert "boom" in json.loads(by_index[1]["outputs"])["traceback"]
        assert by_index[2]["status"] == "failed" and by_index[2]["reason"] == "not this time"
        assert json.loads(by_index[0]["outputs"]) == {"extra": [0, 1]}
        ok_rows = {i: by_index[i] for i in (0, 3)}

        s = sweep(flaky, points, store=store, executor=pool, progress=False)
        assert s.ran == 0 and sorted(CALLS) == [0, 1, 2, 3]  # failures not rerun unasked

        s = sweep(flaky, points, store=store, executor=pool, progress=False, retry_failed=True)
        assert s.ran == 2 and (s.ok, s.failed) == (3, 1)
    after = {json.loads(r["inputs"])["index"]: r for r in rows(store).values()}
    assert after[2]["status"] == "ok" and after[2]["attempts"] == 2
    assert after[1]["status"] == "error" and after[1]["attempts"] == 2
    assert {i: after[i] for i in (0, 3)} == ok_rows


def blas_threads(point):
    """A test task: the thread counts of the BLAS libraries of the worker that runs it."""
    import scipy.linalg  # noqa: F401  (a task's own imports load scipy's BLAS, if not yet)
    from threadpoolctl import threadpool_info

    counts = sorted(d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas")
    return {"status": "ok", "value": float(max(counts)), "counts": counts}


@pytest.mark.parametrize("workers", [1, 2])
def test_local_workers_share_the_cores_out_among_their_blas(tmp_path, workers):
    """Each local worker's BLAS (numpy's and scipy's: two libraries) gets cpus // workers
    threads, at least one: with as many workers as cores, BLAS threads of one worker had
    taken the cores of the others."""
    from fits.sweep import _cpus

    store = str(tmp_path / "runs.sqlite")
    sweep(blas_threads, [{"index": i} for i in range(2)], store=store, workers=workers,
          progress=False)
    want = max(1, _cpus() // workers)
    for r in rows(store).values():
        assert r["status"] == "ok", r["reason"]
        counts = json.loads(r["outputs"])["counts"]
        assert len(counts) >= 1 and set(counts) == {want}, counts


def _as_from_a_terminal():
    # a command started from a terminal has Ctrl-C's default disposition; a test run started
    # in the background of a non-interactive shell has SIGINT ignored, which its children
    # would inherit (Python then installs no KeyboardInterrupt handler)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli(*args, **kwargs):
    return subprocess.Popen([sys.executable, "-m", "fits.cli", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_as_from_a_terminal, **kwargs)


def count_rows(path):
    if not os.path.exists(path):
        return 0
    try:
        con = sqlite3.connect(path, timeout=5)
        try:
            return con.execute("SELECT COUNT(*) FROM points").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:  # the table is not made yet
        return 0


def wait_for_rows(path, n, proc, timeout=60.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if count_rows(path) >= n:
            return
        if proc.poll() is not None:
            raise AssertionError(f"sweep ended early: {proc.communicate()}")
        time.sleep(0.05)
    raise AssertionError(f"fewer than {n} rows after {timeout} s")


def end_group(proc):
    """SIGKILL whatever of the sweep's process group is left (its orphaned workers)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


# 80 points of 0.15 s on 2 workers: a 6 s window in which to kill the sweep mid-run, a margin
# for a test process held up on a loaded machine. The Ctrl-C test stops early, so it takes
# more points (a 15 s window) at no cost.
N_SLEEP = 80
N_CTRL_C = 200


def sleep_sweep(n):
    return ["sweep", "sleep", "--index", f"0:{n - 1}:1", "--seconds", "0.15", "--no-progress"]


SLEEP = sleep_sweep(N_SLEEP)


def kill_and_resume(store, where):
    """Kill a sleep sweep mid-run with SIGKILL, rerun it; check every point stored once."""
    proc = cli(*SLEEP, "--store", store, *where)
    try:
        wait_for_rows(store, 6, proc)
        os.kill(proc.pid, signal.SIGKILL)  # the process running fits.sweep, mid-run
        proc.wait(timeout=10)
    finally:
        end_group(proc)
    before = rows(store)
    assert 6 <= len(before) < N_SLEEP, len(before)  # killed mid-run
    con = sqlite3.connect(store)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()

    proc = cli(*SLEEP, "--store", store, *where)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert f"this run stored {N_SLEEP - len(before)} ({len(before)} were stored already)" in out
    after = rows(store)
    indexes = sorted(json.loads(r["inputs"])["index"] for r in after.values())
    assert indexes == list(range(N_SLEEP))  # every point, exactly once
    assert all(r["status"] == "ok" and r["attempts"] == 1 for r in after.values())
    assert {k: after[k] for k in before} == before  # no finished row changed
    con = sqlite3.connect(store)
    runs = con.execute("SELECT finished, stored FROM runs ORDER BY id").fetchall()
    con.close()
    assert runs[0][0] is None and runs[1] [1] == N_SLEEP - len(before)  # the kill left it open


def test_sigkill_mid_sweep_then_resume_local_processes(tmp_path):
    kill_and_resume(str(tmp_path / "runs.sqlite"), ["--workers", "2"])


def group_pids(pgid):
    """The pids of the live (not zombie) processes in a process group (Linux /proc)."""
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(name))
    return out


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_workers_end_when_the_sweep_is_killed(tmp_path):
    # points of 30 s: a worker left running would still be computing after the check
    store = str(tmp_path / "runs.sqlite")
    proc = cli("sweep", "sleep", "--index", "0:3:1", "--seconds", "30", "--no-progress",
               "--store", store, "--workers", "2")
    try:
        deadline = time.monotonic() + 60
        while len(group_pids(proc.pid)) < 3 and time.monotonic() < deadline:
            time.sleep(0.1)  # the sweep and its two workers (and the fork server) started
        workers = [p for p in group_pids(proc.pid) if p != proc.pid]
        assert len(workers) >= 2, workers
        time.sleep(1.0)  # the workers are inside their first point
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 15
        while group_pids(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert group_pids(proc.pid) == []  # every worker ended itself, well before 30 s
    finally:
        end_group(proc)


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def test_sigkill_mid_sweep_then_resume_dask_cluster(tmp_path, cluster):
    kill_and_resume(str(tmp_path / "runs.sqlite"), ["--scheduler", cluster.scheduler_address])


def test_dask_client_is_the_same_code_path(tmp_path, cluster):
    from distributed import Client

    store = str(tmp_path / "runs.sqlite")
    with Client(cluster) as client:
        s = sweep("barrel", GRID, store=store, executor=client, progress=False)
    assert (s.ok, s.stored) == (6, 6)
    for row in rows(store).values():
        point = json.loads(row["inputs"])
        assert row["value"] == barrel.from_volume(point["volume"], point["contact_angle"]).energy
        assert row["pid"] != os.getpid()  # computed on a cluster worker


@pytest.mark.parametrize("whole_group", [False, True], ids=["parent", "terminal"])
def test_ctrl_c_exits_cleanly_with_what_was_stored(tmp_path, whole_group):
    store = str(tmp_path / "runs.sqlite")
    proc = cli(*sleep_sweep(N_CTRL_C), "--store", store, "--workers", "2")
    try:
        wait_for_rows(store, 4, proc)
        # a terminal's Ctrl-C reaches the whole foreground group, workers included
        (os.killpg if whole_group else os.kill)(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        end_group(proc)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted; rerun the same command to resume" in err
    stored = rows(store)
    assert 4 <= len(stored) < N_CTRL_C and all(r["status"] == "ok" for r in stored.values())
    assert f"{len(stored)} ok, 0 failed, {N_CTRL_C - len(stored)} not stored" in out
    con = sqlite3.connect(store)
    assert con.execute("SELECT interrupted FROM runs").fetchone()[0] == 1
    con.close()


def test_progress_bar_on_a_terminal_only(tmp_path, capsys):
    import fcntl
    import pty
    import struct
    import termios

    points = [{"index": i, "seconds": 0.0} for i in range(4)]
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        sweep("sleep", points, store=str(tmp_path / "a.sqlite"), executor=pool)
    assert capsys.readouterr().err == ""  # pytest's captured stderr is not a terminal
    args = ["sweep", "sleep", "--index", "0:3:1", "--seconds", "0", "--workers", "1"]
    main, sub = pty.openpty()
    # a fresh pty is 0 x 0 characters; a terminal has a size
    fcntl.ioctl(sub, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    try:
        proc = subprocess.run([sys.executable, "-m", "fits.cli", *args, "--store",
                               str(tmp_path / "b.sqlite")], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=sub, timeout=60)
        os.close(sub)
        chunks = []
        while True:
            try:
                chunk = os.read(main, 65536)
            except OSError:  # EIO: the terminal's other side is closed and drained
                break
            if not chunk:
                break
            chunks.append(chunk)
        shown = b"".join(chunks).decode(errors="replace")
    finally:
        os.close(main)
    assert proc.returncode == 0 and "4/4" in shown


def test_bad_sweep_input(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    cases = [
        (("nope", GRID), {}, "task must be one of"),
        (("barrel", [{"volume": 1.0}]), {}, "needs input 'contact_angle'"),
        (("barrel", [{"volume": 1.0, "contact_angle": 10.0, "x": 1}]), {}, "unknown input 'x'"),
        (("barrel", [{"volume": float("nan"), "contact_angle": 10.0}]), {}, "volume must be finite"),
        (("barrel", [{"volume": 1.0, "contact_angle": 190.0}]), {}, r"contact_angle must be in \[0, 180\)"),
        (("barrel", [[1.0, 10.0]]), {}, "a point must be a dict"),
        (("barrel", GRID), {"workers": 0}, "workers must be an integer >= 1"),
        (("barrel", GRID), {"workers": 2, "executor": object()}, "workers or executor"),
        (("barrel", GRID), {"executor": object()}, "executor must be a concurrent.futures"),
        (("detach", [{"contact_angle": 30.0, "bond": 0.0}]), {}, "bond must be a number > 0"),
        ((lambda p: p, GRID), {}, "module-level function"),
    ]
    for args, kwargs, needle in cases:
        with pytest.raises((ValueError, NotImplementedError), match=needle):
            sweep(*args, store=store, progress=False, **kwargs)
    sweep("barrel", GRID[:1], store=store, workers=1, progress=False)
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        sweep("barrel", GRID[:1], store=store, workers=0)  # even with nothing left to run
    with pytest.raises(ValueError, match="store: no such file"):
        load(str(tmp_path / "missing.sqlite"))
    (tmp_path / "junk.sqlite").write_text("not a database, just text " * 100)
    with pytest.raises(ValueError, match="is not a fiberdrop sweep store"):
        load(str(tmp_path / "junk.sqlite"))


@pytest.mark.parametrize("argv, needle", [
    (["sweep", "barrel", "--volume", "10:x", "--contact-angle", "10", "--store", "S"],
     "argument --volume: '10:x' is not a number"),
    (["sweep", "barrel", "--volume", "80:10:10", "--contact-angle", "10", "--store", "S"],
     "argument --volume: '80:10:10': a range needs step > 0"),
    (["sweep", "barrel", "--volume", "1:1e9:1", "--contact-angle", "10", "--store", "S"],
     "more than 100000"),
    (["sweep", "barrel", "--volume", "-1", "--contact-angle", "10", "--store", "S"],
     "volume must be a number > 0"),
    (["sweep", "barrel", "--volume", "1", "--contact-angle", "10", "--store", "S",
      "--workers", "0"], "--workers must be >= 1"),
    (["sweep", "barrel", "--volume", "1", "--contact-angle", "10", "--store", "S",
      "--workers", "2", "--scheduler", "tcp://x:1"], "not allowed with argument --workers"),
    (["sweep", "barrel", "--volume", "1", "--contact-angle", "10", "--store", "S",
      "--scheduler", "bogus"], "--scheduler: cannot reach 'bogus'"),
    (["sweep", "barrel", "--volume", "1", "--contact-angle", "10"], "--store"),
    (["sweep", "detach", "--contact-angle", "10", "--bond", "0", "--store", "S"], "bond"),
    (["sweep", "sleep", "--index", "1", "--seconds", "-1", "--store", "S"], "seconds must be"),
    (["sweep", "nope"], "invalid choice"),
])
def test_bad_sweep_cli_input_is_one_line_and_status_2(tmp_path, capsys, argv, needle):
    argv = [str(tmp_path / "s.sqlite") if a == "S" else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors exit
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert needle in err
    assert len(err.strip().splitlines()) == 1


def test_solve_task_through_the_sweep(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    points = [{"volume": 37.8, "contact_angle": 30.0},
              {"volume": 100.0, "contact_angle": 30.0, "tilt": 90.0, "bond": 0.01}]
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        s = sweep("solve", points, store=store, executor=pool, progress=False)
    assert s.ok == 2
    frame = load(store).set_index("output.method")  # "method" is also an input (the request)
    exact = frame.loc["closed_form"]
    assert exact["value"] == barrel.from_volume(37.8, 30.0).energy and exact["uncertainty"] == 0
    slides = frame.loc["slides"]
    assert slides["morphology"] == "none" and np.isnan(slides["value"])
    assert "slides" in slides["reason"]


def die(point):
    """A test task that takes its worker process down with it."""
    os._exit(1)


def test_a_dead_worker_loses_its_points_but_stores_nothing_false(tmp_path):
    store = str(tmp_path / "runs.sqlite")
    s = sweep(die, [{"i": 1}, {"i": 2}], store=store, workers=1, progress=False)
    assert (s.stored, s.lost, s.ok, s.failed) == (0, 2, 0, 0)
    assert "executor failed" in s.message and "BrokenProcessPool" in s.message
    assert rows(store) == {}  # nothing is marked failed for what the task did not say
