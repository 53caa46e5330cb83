"""fiberdrop solve and demo: method, reason, effects, outputs and exit status."""

import json
import subprocess
import sys

import numpy as np
import pytest

import barrel
from fits.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def bad_input(capsys, argv, in_subprocess):
    """(exit status, stderr) of ``fiberdrop argv``: in a real process (what a shell sees, no
    traceback) for the first case of each list, in this one for the rest (3 s less each)."""
    if in_subprocess:
        proc = subprocess.run([sys.executable, "-m", "fits.cli", *argv], capture_output=True,
                              text=True)
        return proc.returncode, proc.stderr
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    return code, capsys.readouterr().err


def test_solve_closed_form_barrel(capsys):
    code, out, _ = run(capsys, "solve", "--volume", "37.8", "--contact-angle", "30",
                       "--shape", "barrel")
    assert code == 0
    assert "method:  closed_form" in out and "effects: surface tension, wetting" in out
    assert f"{barrel.from_volume(37.8, 30.0).energy:.12g}" in out


def test_solve_vertical_fiber_writes_json_mesh_and_plot(capsys, tmp_path):
    js, ply, png = tmp_path / "r.json", tmp_path / "r.ply", tmp_path / "r.png"
    code, out, _ = run(capsys, "solve", "--volume", "100", "--tilt", "90", "--bond", "0.01",
                       "--advancing", "40", "--receding", "20", "--json", str(js),
                       "--mesh", str(ply), "--plot", str(png))
    assert code == 0 and "vertical_shooting" in out and "hysteresis" in out
    data = json.loads(js.read_text())
    assert data["contact_angles"][0] == 40.0
    assert ply.read_text().startswith("ply") and png.stat().st_size > 1000


def test_solve_si_reports_si_values(capsys):
    code, out, _ = run(capsys, "solve", "--si", "--radius", "4e-4", "--gravity", "0",
                       "--volume", "37.8", "--shape", "barrel")
    assert code == 0
    line = next(l for l in out.splitlines() if l.startswith("energy_si [J]"))
    expected = barrel.from_volume(37.8, 30.0).energy * 0.072 * 4e-4**2
    assert float(line.split()[-1]) == pytest.approx(expected, rel=1e-10)


def test_solve_slides(capsys):
    code, out, _ = run(capsys, "solve", "--volume", "150", "--tilt", "90", "--bond", "0.01",
                       "--advancing", "40", "--receding", "20")
    assert code == 0 and "method:  slides" in out and "sliding volume V_R = 109.1" in out


def test_solve_not_converged_exits_3(capsys):
    code, _, err = run(capsys, "solve", "--volume", "100", "--contact-angle", "20",
                       "--shape", "barrel", "--method", "mesh", "--edge-length", "0.1",
                       "--max-time", "0.05")
    assert code == 3 and "did not converge" in err


BAD = [
    (["solve", "--volume", "-1"], "volume must be > 0"),
    (["solve", "--contact-angle", "190"], "contact_angle must be in [0, 180)"),
    (["solve", "--tilt", "120"], "tilt must be in [0, 90]"),
    (["solve", "--advancing", "40"], "given together"),
    (["solve", "--bond", "0.01", "--tilt", "45", "--advancing", "40", "--receding", "20"],
     "not supported"),
    (["solve", "--si", "--radius", "-1"], "radius must be > 0"),
]


@pytest.mark.parametrize("argv, needle", BAD)
def test_solve_bad_input_is_one_line_and_status_2(capsys, argv, needle):
    code, err = bad_input(capsys, argv, argv == BAD[0][0])
    assert code == 2, err
    assert needle in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


class _Stream:
    def __init__(self, tty):
        self.tty, self.text = tty, ""

    def isatty(self):
        return self.tty

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_shows_on_a_terminal_after_a_second_and_is_quiet_otherwise():
    from types import SimpleNamespace

    from fits.cli import _Progress

    mesh = SimpleNamespace(faces=np.zeros((10, 3)))
    for tty in (True, False):
        stream = _Stream(tty)
        progress = _Progress(stream)
        progress("newton", mesh, 1e-3)  # within the first second: nothing
        assert stream.text == ""
        progress.start -= 2.0  # as if two seconds had passed
        progress("newton", mesh, 1e-3)
        progress.close()
        assert ("newton" in stream.text) == tty
