"""fiberdrop measure: from dimensions or an outline; exit 2 on bad input, 3 when not a barrel."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import barrel
from fits.cli import main
from outlines import barrel_outline


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def value(out, label):
    """The number printed after a label in a one-record table."""
    line = next(ln for ln in out.splitlines() if ln.startswith(label))
    return float(line[len(label):].split()[0])


def test_length_and_thickness(capsys):
    code, out, _ = run(capsys, "measure", "--length", "8.1", "--thickness", "1.4")
    assert code == 0
    b = barrel.from_dimensions(8.1, 1.4)
    assert value(out, "contact_angle [deg]") == pytest.approx(b.contact_angle, rel=1e-11)
    assert value(out, "volume V/r^3 [-]") == pytest.approx(b.volume, rel=1e-11)
    s = barrel.sensitivity(b.volume, b.contact_angle)
    assert value(out, "theta change per 1 % length error [deg]") == pytest.approx(
        0.01 * abs(s.dtheta_dlength), rel=1e-10)


def test_dimensions_in_metres(capsys):
    R = 1e-4
    code, out, _ = run(capsys, "measure", "--length", str(8.1 * R), "--thickness",
                       str(1.4 * R), "--radius", str(R))
    assert code == 0
    b = barrel.from_dimensions(8.1, 1.4)
    # printed to 12 digits
    assert value(out, "contact_angle [deg]") == pytest.approx(b.contact_angle, rel=1e-11)
    assert value(out, "volume [unit^3]") == pytest.approx(b.volume * R**3, rel=1e-11)


@pytest.mark.parametrize("pair, func", [
    (("--thickness", "1.4", "--volume", "69.6"), barrel.from_thickness_and_volume),
    (("--length", "8.1", "--volume", "69.6"), barrel.from_length_and_volume),
])
def test_with_a_volume(capsys, pair, func):
    code, out, _ = run(capsys, "measure", *pair)
    assert code == 0
    b = func(float(pair[1]), float(pair[3]))
    assert value(out, "contact_angle [deg]") == pytest.approx(b.contact_angle, rel=1e-11)


@pytest.fixture()
def outline_csv(tmp_path):
    b = barrel.from_volume(300.0, 30.0)
    z, r = barrel_outline(b, rng=np.random.default_rng(1))
    path = tmp_path / "outline.csv"
    pd.DataFrame({"z": z * 40.0 + 300.0, "r": r * 40.0}).to_csv(path, index=False)
    return path


def test_profile_fit_with_plot_and_json(capsys, outline_csv, tmp_path):
    png, js = tmp_path / "fit.png", tmp_path / "fit.json"
    code, out, _ = run(capsys, "measure", "--profile", str(outline_csv), "--radius", "40",
                       "--plot", str(png), "--json", str(js))
    assert code == 0
    data = pd.read_csv(outline_csv)
    fit = barrel.fit_profile(data["z"], data["r"], fiber_radius=40.0)
    assert value(out, "contact_angle [deg]") == pytest.approx(fit.contact_angle, rel=1e-10)
    assert "verdict: consistent with a barrel" in out
    assert png.stat().st_size > 10_000
    assert json.loads(js.read_text())["is_barrel"] is True


def test_headerless_profile(capsys, outline_csv, tmp_path):
    bare = tmp_path / "bare.csv"
    pd.read_csv(outline_csv).to_csv(bare, index=False, header=False)
    code, out, _ = run(capsys, "measure", "--profile", str(bare), "--radius", "40")
    assert code == 0 and "contact_angle [deg]" in out


def test_not_a_barrel_exits_3(capsys, tmp_path):
    rng = np.random.default_rng(6)
    zu, ru = barrel_outline(barrel.from_dimensions(9.0, 2.4), outliers=0.0, rng=rng)
    zl, rl = barrel_outline(barrel.from_dimensions(9.0, 2.7), outliers=0.0, rng=rng)
    path = tmp_path / "sag.csv"
    pd.DataFrame({"z": np.concatenate([zu[ru > 0], zl[rl < 0]]),
                  "r": np.concatenate([ru[ru > 0], rl[rl < 0]])}).to_csv(path, index=False)
    code, out, _ = run(capsys, "measure", "--profile", str(path), "--radius", "1")
    assert code == 3
    assert "sagging under gravity" in out


@pytest.mark.parametrize("argv, needle", [
    (["measure", "--length", "-1", "--thickness", "1.4"], "length must be in (0, inf)"),
    (["measure", "--length", "nan", "--thickness", "1.4"], "length must be finite"),
    (["measure", "--length", "20", "--thickness", "1.4"], "length 20 [r] is too large for "
     "thickness 1.4"),
    (["measure", "--length", "8.1"], "give exactly two of --length, --thickness, --volume"),
    (["measure", "--length", "8", "--thickness", "1", "--volume", "9"], "give exactly two"),
    (["measure", "--length", "8.1", "--thickness", "1.4", "--radius", "0"],
     "fiber_radius must be in (0, inf)"),
    (["measure", "--length", "8.1", "--thickness", "1.4", "--plot", "x.png"],
     "--plot needs --profile"),
    (["measure", "--profile", "/nonexistent/outline.csv"], "profile: cannot read"),
])
def test_bad_input_gives_status_2(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("argv", [["measure", "--length", "20", "--thickness", "1.4"],
                                  ["measure", "--thickness", "abc"]])
def test_bad_input_is_one_line_without_traceback(argv):
    proc = subprocess.run([sys.executable, "-m", "fits.cli", *argv], capture_output=True,
                          text=True)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "Traceback" not in proc.stderr


def test_profile_errors_exit_2(capsys, tmp_path, outline_csv):
    short = tmp_path / "short.csv"
    short.write_text("z,r\n0,1\n1,2\n2,1\n")
    code, _, err = run(capsys, "measure", "--profile", str(short), "--radius", "1")
    assert code == 2 and "at least 4 points to fit 3 parameters" in err
    code, _, err = run(capsys, "measure", "--profile", str(outline_csv))
    assert code == 2 and "fiber_radius must be given for this outline" in err
    text = tmp_path / "text.csv"
    text.write_text("z,r\n0,a\n1,2\n")
    code, _, err = run(capsys, "measure", "--profile", str(text), "--radius", "1")
    assert code == 2 and "not numbers" in err
