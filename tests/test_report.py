"""fiberdrop report: one self-contained HTML page and a Markdown twin, numbers from the store."""

import base64
import concurrent.futures
import os
import struct
from html.parser import HTMLParser

import numpy as np
import pytest

import clam3d
import fake_detach
from fits import detachment_table, load
from fits.cli import main
from fits.compare import estimate
from fits.detachment import detachment_cell
from fits.fit import fit_force_balance, fit_power_law
from fits.reporting import write_report
from fits.store import Store, point_key

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THETA = np.arange(10.0, 81.0, 10.0)
BONDS = [0.0002, 0.001, 0.0044, 0.01, 0.0218]


class Page(HTMLParser):
    """Tables by id (rows of cell text) and the src of every img."""

    def __init__(self):
        super().__init__()
        self.tables, self.images, self.headings, self.paragraphs = {}, [], [], []
        self._table = self._row = self._cell = None
        self._in_heading = self._in_p = False

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(attrs["id"], [])
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(attrs["src"])
        elif tag == "h2":
            self._in_heading = True
            self.headings.append("")
        elif tag == "p":
            self._in_p = True
            self.paragraphs.append("")

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._table.append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None
        elif tag == "h2":
            self._in_heading = False
        elif tag == "p":
            self._in_p = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._in_heading:
            self.headings[-1] += data
        if self._in_p:
            self.paragraphs[-1] += data


def png_size(data):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])  # IHDR width, height


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("report") / "runs.sqlite")
    mp = pytest.MonkeyPatch()
    mp.setattr(clam3d, "detachment_volume", fake_detach.fake_detachment_volume, raising=False)
    try:
        with concurrent.futures.ThreadPoolExecutor(2) as pool:
            detachment_table(THETA, BONDS, store=path, executor=pool, progress=False)
    finally:
        mp.undo()
    # morphology-map rows, in the schema fits.tasks documents for the task "map"
    with Store(path) as db:
        for bo in (0.0, 0.0218):
            for curve, scale in (("barrel limit", 1.0), ("clamshell limit", 0.4)):
                for theta in (20.0, 40.0, 60.0):
                    point = {"bond": bo, "contact_angle": theta, "curve": curve}
                    row = {"status": "ok", "value": scale * theta ** 2 * (1 + 10 * bo),
                           "uncertainty": 0.5, "reason": "made up for the test",
                           "outputs": {"kind": "lost stability"}, "wall_time": 1.0}
                    db.write(point_key("map", point), "map", point, row)
    return path


@pytest.fixture(scope="module")
def report(store, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    paths = write_report(store, str(out))
    page = Page()
    with open(out / "report.html", encoding="utf-8") as fh:
        page.feed(fh.read())
    page.close()
    return out, paths, page


def test_html_parses_and_every_figure_is_embedded_and_not_empty(report):
    out, paths, page = report
    assert page.headings == ["Detachment volumes", "Morphology maps", "Provenance"]
    assert len(page.images) == 3  # Fig. 7, residuals, maps
    for src in page.images:
        assert src.startswith("data:image/png;base64,")  # nothing outside the page
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
        width, height = png_size(data)
        # an empty axes is ~5-10 kB at this size; drawn points, lines and legends add more
        assert width >= 400 and height >= 300 and len(data) > 20_000
    assert [os.path.basename(p) for p in paths[:2]] == ["report.html", "report.md"]


def test_markdown_twin_has_the_same_tables_and_its_figures_beside_it(report):
    out, _, page = report
    md = (out / "report.md").read_text()
    for name in ("fig7.png", "residuals.png", "maps.png"):
        assert f"]({name})" in md
        png_size((out / name).read_bytes())
    for rows in page.tables.values():
        for row in rows[1:]:
            assert "| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" in md


def test_numbers_in_the_report_equal_the_stores(store, report):
    _, _, page = report
    frame = load(store, task="detach")
    table = page.tables["detachment-points"]
    header, body = table[0], table[1:]
    assert len(body) == len(frame) == 40
    col = {name: header.index(name) for name in header}
    by_point = {(r.contact_angle, r.bond): r for r in frame.itertuples()}
    for cells in body:
        row = by_point[(float(cells[col["theta [deg]"]]), float(cells[col["Bo [-]"]]))]
        if row.status == "ok":
            assert float(cells[col["V_R,critical [-]"]]) == row.value  # exact, not rounded
            assert float(cells[col["uncertainty [-]"]]) == row.uncertainty
        else:
            assert cells[col["V_R,critical [-]"]] == "" and cells[col["status"]] == row.status
        assert cells[col["reason"]] == row.reason and cells[col["kind"]] == row.kind
        # wall time to 3 significant digits: within 5e-3 relative
        assert float(cells[col["wall time [s]"]]) == pytest.approx(row.wall_time, rel=5e-3)

    pivot = page.tables["detachment-table"]
    assert pivot[0][1:] == [f"Bo = {b:g}" for b in BONDS] and len(pivot) == 9
    cell = pivot[1 + list(THETA).index(30.0)][1 + BONDS.index(0.0044)]
    row = by_point[(30.0, 0.0044)]
    assert cell == detachment_cell(row.value, row.uncertainty, row.status, row.kind)

    ok = frame[(frame.status == "ok") & (frame.contact_angle < 90)]
    args = (ok.contact_angle, ok.bond, ok.value, ok.uncertainty)
    full, restricted = fit_power_law(*args), fit_force_balance(*args)
    coefficients = {r[0]: r for r in page.tables["coefficients"][1:]}
    fitted = coefficients["fitted: A (cos theta)^a Bo^b"]
    ci = full.interval(0.95)
    assert fitted[1:4] == [estimate(full.A, *ci["A"]), estimate(full.a, *ci["a"]),
                           estimate(full.b, *ci["b"])]
    assert fitted[4] == "39"  # the fake's failed point is left out
    held = coefficients["force balance: Bo V = A (cos theta)^a"]
    assert held[3] == "-1 (held)" and held[2] == estimate(restricted.a,
                                                          *restricted.interval()["a"])
    shown = {(float(r[0]), float(r[1])): float(r[3]) for r in page.tables["residuals"][1:]}
    mine = dict(zip(zip(full.data["contact_angle"], full.data["bond"]), full.residuals))
    assert shown.keys() == mine.keys()
    for k, r in mine.items():  # printed to 3 significant digits: within 5e-3 relative
        assert shown[k] == pytest.approx(r, rel=5e-3)

    maps = page.tables["map-points"][1:]
    stored = load(store, task="map")
    assert len(maps) == len(stored) == 12
    values = {(float(r[0]), float(r[1]), r[2]): float(r[3]) for r in maps}
    for r in stored.itertuples():
        assert values[(r.bond, r.contact_angle, r.curve)] == r.value


def test_the_fake_data_lead_to_the_seed_verdicts(report):
    # the fake is the seed's law with 1 % noise: its exponents should lie inside our intervals
    _, _, page = report
    seed = next(p for p in page.paragraphs if p.startswith("Against the seed: "))
    assert "The seed's exponent of cos theta, 0.442, lies inside" in seed
    assert "the seed's Bo exponent, -1.129, lies inside" in seed
    balance = next(p for p in page.paragraphs if p.startswith("Force balance: "))
    assert "The data reject the force balance's Bo^-1" in balance


def test_provenance_names_the_runs_and_settings(report):
    _, _, page = report
    runs = page.tables["runs"]
    assert len(runs) == 2 and runs[1][1] == "detach" and runs[1][6] == "40"
    assert any("located fold: points): 0.01: 40." in p for p in page.paragraphs)


def test_report_cli_and_its_bad_input(store, tmp_path, capsys):
    assert main(["report", "--store", store, "--out", str(tmp_path / "r")]) == 0
    assert "report.html" in capsys.readouterr().out
    assert main(["report", "--store", str(tmp_path / "none.sqlite"), "--out", "x"]) == 2
    assert "store: no such file" in capsys.readouterr().err
    assert main(["report", "--store", store, "--level", "1.5"]) == 2
    assert "--level must be in (0, 1)" in capsys.readouterr().err


def test_an_empty_store_reports_that_it_is_empty(tmp_path):
    path = str(tmp_path / "empty.sqlite")
    Store(path).close()
    write_report(path, str(tmp_path / "r"))
    assert "The store has no detachment points" in (tmp_path / "r" / "report.html").read_text()


def test_the_report_shows_each_map_point_once_the_newest_row_of_a_rerun(tmp_path):
    # an equal-energy point run twice (its band, "within", changed with the limits): both
    # rows stay stored, the report shows the later one and says one is superseded
    from fits.reporting import _map_section

    path = str(tmp_path / "maps.sqlite")
    with Store(path) as db:
        for within, value in (([[5.0, 50.0]], 20.0), ([[5.0, 80.0]], 25.0)):
            point = {"bond": 0.0218, "contact_angle": 30.0, "curve": "equal energy",
                     "within": within}
            row = {"status": "ok", "value": value, "uncertainty": 0.1, "reason": "stand-in",
                   "outputs": {}, "wall_time": 1.0}
            db.write(point_key("map", point), "map", point, row)
    section = _map_section(load(path))
    (table,) = [b for b in section.blocks if getattr(b, "id", None) == "map-points"]
    text = " ".join(b for b in section.blocks if isinstance(b, str))
    assert "1 map points" in text and "1 older row(s)" in text
    assert len(table.frame) == 1
    assert float(table.frame.iloc[0]["V_R [-]"]) == 25.0
