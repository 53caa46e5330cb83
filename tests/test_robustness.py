"""Hard mesh cases end in a stated outcome: converged, or a failure said in the result.

Never NaN, never a vertex inside the fiber, never a silently wrong shape (a barrel that
rolled up is not reported as a converged barrel).
"""

import math

import numpy as np
import pytest

import clam3d
from clam3d import Scene


def check_outcome(eq):
    for name in ("energy", "pressure", "volume", "area_lv", "area_sl", "length", "thickness",
                 "residual"):
        assert math.isfinite(getattr(eq, name)), name
    r = np.hypot(eq.vertices[:, 1], eq.vertices[:, 2])
    # the one-sided constraint projects vertices onto r = 1; rounding may leave 1 - 1e-15
    assert r.min() >= 1.0 - 1e-12
    if eq.converged:
        assert eq.residual <= eq.tol
        assert eq.morphology in ("barrel", "clamshell")
        assert eq.volume == pytest.approx(eq.scene.volume, rel=1e-9)
    else:
        assert eq.reason  # says why
    if eq.morphology not in ("barrel", "clamshell"):
        assert not eq.converged


DEFAULT = [  # (V_R, theta, Bo, shape)
    (5.0, 150.0, 0.0, "clamshell"),
    (50.0, 30.0, 0.0218, "clamshell"),
    (200.0, 5.0, 0.0, "barrel"),
    (100.0, 20.0, 0.05, "barrel"),
]
WIDE = [(v, t, bo, shape) for v in (5.0, 300.0, 3000.0) for t in (5.0, 30.0, 90.0, 150.0)
        for bo in (0.0, 0.01, 0.1) for shape in ("barrel", "clamshell")]


@pytest.mark.parametrize("volume, theta, bond, shape", DEFAULT)
def test_hard_cases_state_their_outcome(volume, theta, bond, shape):
    eq = clam3d.solve(Scene(volume, theta, bond=bond, shape=shape), method="mesh", max_time=60.0)
    check_outcome(eq)


@pytest.mark.slow
@pytest.mark.parametrize("volume, theta, bond, shape", WIDE)
def test_wide_grid_states_its_outcome(volume, theta, bond, shape):
    eq = clam3d.solve(Scene(volume, theta, bond=bond, shape=shape), method="mesh", max_time=120.0)
    check_outcome(eq)
