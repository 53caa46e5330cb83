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


def test_demo_reports_every_case_honestly(demo):
    _, frame = demo
    # closed form, shooting and "slides" are exact answers; mesh rows carry their own verdict
    exact_rows = frame[frame["method"].isin(["closed_form", "vertical_shooting", "slides"])]
    assert exact_rows["converged"].all()
    mesh_rows = frame[frame["method"] == "mesh"]
    assert mesh_rows["energy [gamma r^2]"].notna().all()
    for _, row in mesh_rows.iterrows():
        assert row["converged"] or "stalled" in row["reason"] or "tol" in row["reason"]
