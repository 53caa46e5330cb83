"""The examples compute: they are imported and run here on small inputs."""

import importlib.util
import math
from pathlib import Path

import pytest


EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow  # about 30 s: the map's curve over many angles
def test_rollup_map_curve_and_figure(tmp_path, capsys):
    rollup_map = load("rollup_map")
    rollup, inflection = rollup_map.rollup_curve([20.0, 60.0, 120.0])
    # below 90 deg the exact stability limit is the inflection limit (README); 1e-9 is the
    # root finder's tolerance with margin
    assert rollup[:2] == pytest.approx(inflection[:2], rel=1e-9)
    assert rollup[0] == pytest.approx(8.123115018, rel=1e-9)  # barrel_stability_check table
    assert math.isnan(rollup[2]) and math.isnan(inflection[2])  # every barrel unstable
    out = tmp_path / "rollup.png"
    rollup_map.main(["--out", str(out), "--points", "6"])
    assert out.stat().st_size > 10_000
    assert "214.735" in capsys.readouterr().out  # the 60 deg row


def test_outline_demo_fits_its_outline(tmp_path, capsys):
    demo = load("outline_demo")
    out = tmp_path / "outline.csv"
    fit = demo.main(["--out", str(out), "--volume", "200", "--contact-angle", "40"])
    lo, hi = fit.interval()
    assert lo <= 40.0 <= hi and fit.is_barrel  # the true angle in its 95 % interval
    lo, hi = fit.interval("fiber_radius")
    assert lo <= demo.PIXELS_PER_RADIUS <= hi
    assert out.stat().st_size > 1000 and "wrote" in capsys.readouterr().out
