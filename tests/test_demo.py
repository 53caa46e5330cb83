"""The README's main job: fiberdrop demo on built-in defaults."""

import pandas as pd
import pytest

import barrel
from fits.demo import run_demo


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return out, run_demo(str(out))


def test_demo_writes_its_table_and_figure(demo):
    out, frame = demo
    assert (out / "demo.png").stat().st_size > 10_000
    table = pd.read_csv(out / "demo.csv")
    assert list(table["method"]) == ["closed_form", "mesh", "mesh", "vertical_shooting", "slides"]
    exact = barrel.from_volume(37.8, 30.0)
    assert table.loc[0, "energy [gamma r^2]"] == pytest.approx(exact.energy, rel=1e-12)
    assert list(table["morphology"])[:3] == ["barrel", "clamshell", "clamshell"]


def test_demo_solves_converge_and_the_clamshells_are_stable(demo):
    _, frame = demo
    assert frame["converged"].all(), frame[["case", "converged", "reason"]].to_string()
    mesh_rows = frame[frame["method"] == "mesh"]
    assert mesh_rows["stable"].eq(True).all()
