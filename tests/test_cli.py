"""The fiberdrop command line: tables, CSV, and exit status 2 on bad input."""

import io
import subprocess
import sys

import pandas as pd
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


def test_barrel_defaults_print_the_validation_volume(capsys):
    code, out, _ = run(capsys, "barrel")
    assert code == 0
    expected = barrel.from_volume(37.8, 30.0)
    assert "volume V/r^3 [-]" in out
    assert f"{expected.energy:.12g}" in out


def test_barrel_csv_grid(capsys):
    code, out, _ = run(capsys, "barrel", "--volume", "10", "100", "--contact-angle", "20", "60",
                       "--csv", "-")
    assert code == 0
    frame = pd.read_csv(io.StringIO(out))
    assert len(frame) == 4
    ref = barrel.from_volume(100.0, 60.0)
    # the volume column is the computed one (equal to the request to ~1e-15)
    row = frame[frame["volume V/r^3 [-]"].round(6).eq(100) & frame["contact_angle [deg]"].eq(60)]
    assert row["energy [gamma r^2]"].item() == pytest.approx(ref.energy, rel=1e-12)


def test_barrel_stability_columns(capsys):
    code, out, _ = run(capsys, "barrel", "--volume", "10", "100", "--contact-angle", "20", "60",
                       "--stability", "--csv", "-")
    assert code == 0
    frame = pd.read_csv(io.StringIO(out))
    # V_R 10 is above the 20 deg roll-up volume 8.12 and below the 60 deg one 214.7
    stable = dict(zip(zip(frame["volume V/r^3 [-]"].round(6), frame["contact_angle [deg]"]),
                      frame["stable"]))
    assert stable == {(10, 20): True, (10, 60): False, (100, 20): True, (100, 60): False}
    assert frame["its mode m"].eq(1).all()
    assert frame["roll-up volume V/r^3 [-]"].where(frame["contact_angle [deg]"].eq(60)).dropna() \
        .to_numpy() == pytest.approx(barrel.rollup_volume(60.0), rel=1e-12)


BAD = [
    (["barrel", "--volume", "-1"], "volume must be in (0, inf)"),
    (["barrel", "--contact-angle", "200"], "contact_angle must be in [0, 180) deg"),
    (["barrel", "--apex", "0.9"], "n must be in (1, inf)"),
    (["barrel", "--volume", "nan"], "volume must be finite"),
    (["barrel", "--volume", "abc"], "invalid float value"),
]


@pytest.mark.parametrize("argv, needle", BAD)
def test_bad_input_is_one_line_and_status_2(capsys, argv, needle):
    code, err = bad_input(capsys, argv, argv == BAD[0][0])
    assert code == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
