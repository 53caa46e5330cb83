"""fits.detachment_table on top of the sweep, with a stand-in for clam3d.detachment_volume."""

import concurrent.futures
import math

import numpy as np
import pytest

import clam3d
import fake_detach
from fits import detachment_table
from fits.detachment import detachment_cell, detachment_pivot

THETA = np.arange(10.0, 81.0, 10.0)
BONDS = [0.0002, 0.001, 0.0044, 0.01, 0.0218]


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(clam3d, "detachment_volume", fake_detach.fake_detachment_volume,
                        raising=False)
    fake_detach.CALLS.clear()
    return fake_detach


def run(store, **kwargs):
    with concurrent.futures.ThreadPoolExecutor(2) as pool:  # in-process: sees the monkeypatch
        return detachment_table(THETA, BONDS, store=store, executor=pool, progress=False,
                                **kwargs)


def test_table_holds_every_point_with_its_uncertainty_or_failure(tmp_path, fake):
    store = str(tmp_path / "runs.sqlite")
    table = run(store, max_time=120.0)
    assert len(table) == 40 and len(fake.CALLS) == 40
    assert all(call[2:] == (0.01, 120.0) for call in fake.CALLS)  # settings passed on
    failed = table[table["status"] != "ok"]
    assert len(failed) == 1 and failed.iloc[0]["kind"] == "failed"
    assert failed.iloc[0]["reason"] == "the fake fails here on purpose"
    assert math.isnan(failed.iloc[0]["volume"])
    ok = table[table["status"] == "ok"]
    for row in ok.itertuples():
        ref = fake.fake_detachment_volume(row.contact_angle, row.bond)
        assert row.volume == ref.value and row.uncertainty == ref.uncertainty
        assert row.kind == "fold" and row.solves == 12
    assert table.attrs["summary"].ok == 39

    pivot = detachment_pivot(table)
    assert pivot.shape == (8, 5)
    assert pivot.loc[80.0, "Bo = 0.0218"] == "failed"
    v = ok[(ok.contact_angle == 30.0) & (ok.bond == 0.0044)].iloc[0]
    assert pivot.loc[30.0, "Bo = 0.0044"] == f"{v.volume:.0f} ± {v.uncertainty:.0f}"  # ~3400, 34
    assert detachment_cell(116789.1, 1167.9, "ok", "fold") == "116789 ± 1168"
    assert detachment_cell(589.67, 5.897, "ok", "fold") == "589.7 ± 5.9"
    assert detachment_cell(math.nan, math.nan, "not converged", "fold") == "not converged (fold)"
    # the finer level not located (theta 20 deg, Bo 0.001, stop 38): the one level's value
    assert detachment_cell(21883.1, math.nan, "not converged", "fold") == (
        "21883 (fold at one resolution; not converged)")
    assert detachment_cell(math.nan, math.nan, "failed", "failed") == "failed"
    assert detachment_cell(3000.0, 40.0, "not converged", "fold") == "3000 ± 40 (not converged)"


def test_rerun_skips_and_retry_reruns_only_the_failure(tmp_path, fake):
    store = str(tmp_path / "runs.sqlite")
    run(store)
    fake.CALLS.clear()
    again = run(store)
    assert fake.CALLS == [] and len(again) == 40
    run(store, retry_failed=True)
    assert [c[:2] for c in fake.CALLS] == [(80.0, 0.0218)]
    other = run(store, tolerance=0.005)  # a different tolerance is a different point
    assert len(other) == 40 and set(other["tolerance"]) == {0.005}


def test_bad_detachment_input(tmp_path, fake):
    store = str(tmp_path / "runs.sqlite")
    for kwargs, needle in [
        (dict(contact_angles=[], bonds=BONDS), "contact_angles must hold at least one"),
        (dict(contact_angles=[30.0], bonds=[0.0]), "bonds must be > 0"),
        (dict(contact_angles=[180.0], bonds=[0.01]), r"contact_angles must be in \[0, 180\)"),
        (dict(contact_angles=[np.nan], bonds=[0.01]), "contact_angles must be finite"),
        (dict(contact_angles=[30.0], bonds=[0.01], tolerance=-1.0), "tolerance must be"),
        (dict(contact_angles=[30.0], bonds=[0.01], max_time=0.0), "max_time must be"),
    ]:
        with pytest.raises(ValueError, match=needle):
            detachment_table(store=store, progress=False, **kwargs)


def test_without_detachment_volume_it_says_so(tmp_path, monkeypatch):
    monkeypatch.delattr(clam3d, "detachment_volume", raising=False)
    with pytest.raises(NotImplementedError, match="needs clam3d.detachment_volume"):
        detachment_table([30.0], [0.01], store=str(tmp_path / "s.sqlite"), progress=False)


def test_the_detach_wrapper_keeps_a_summary_of_the_last_equilibrium(monkeypatch):
    import json

    from fits.sweep import run_point
    from fits.tasks import TASKS, detach_point

    last = clam3d.solve(clam3d.Scene(37.8, 30.0))

    def limit(contact_angle, bond, **options):
        assert options == {"tolerance": 0.01}  # no max_time when not given
        return fake_detach.Limit(100.0, 0.5, "fold", True, "a fold", 7, 1.5, last)

    monkeypatch.setattr(clam3d, "detachment_volume", limit, raising=False)
    row = run_point(detach_point, TASKS["detach"].prepare({"contact_angle": 30.0, "bond": 0.01}))
    assert row["status"] == "ok" and row["value"] == 100.0 and row["uncertainty"] == 0.5
    assert row["outputs"]["last"]["energy"] == last.energy
    assert row["outputs"]["last"]["morphology"] == "barrel"
    assert row["outputs"]["kind"] == "fold" and row["outputs"]["solves"] == 7
    json.dumps(row["outputs"])  # storable
