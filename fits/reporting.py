"""The report of a sweep store: one self-contained HTML page and its Markdown twin.

``write_report(store, out)`` reads the store (:func:`fits.load`) and writes ``report.html``
(figures embedded as base64 PNG, no other file needed) and ``report.md`` (the same text and
tables; the figures as PNG files beside it). Sections: the detachment table (theta x Bo, and
every point with its status and reason), the fitted correlation with its intervals beside the
seed's and the force balance's, the model comparison, residuals, morphology maps when the
store has "map" rows, and provenance (versions, accuracy settings, wall time, machines).

Both renderings come from one list of sections, so they say the same thing. Numbers a reader
may want to check against the store are printed in full (Python's shortest round-trip form).
"""

import base64
import html
import os
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from . import figures
from .compare import compare_models, compare_with_seed, estimate
from .detachment import detachment_frame, detachment_pivot
from .fit import SEED_EXPONENTS, SEED_PREFACTOR, fit_force_balance, fit_power_law
from .maps import current_rows
from .provenance import machine, package_version
from .store import now
from .sweep import load, load_runs


@dataclass
class Table:
    """A table of strings (already formatted, so both renderings print the same)."""

    id: str
    frame: pd.DataFrame
    caption: str


@dataclass
class Figure:
    id: str
    png: bytes
    caption: str


@dataclass
class Section:
    title: str
    id: str
    blocks: list = field(default_factory=list)  # str paragraphs, Tables and Figures


def full_number(x):
    """A number as Python's shortest round-trip text ("" for missing): parses back exactly."""
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return ""
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    return str(x)


def _text(x):
    if x is None or (isinstance(x, float) and np.isnan(x)):
        return ""
    return str(x)


def _points_table(table):
    cols = {"contact_angle": "theta [deg]", "bond": "Bo [-]", "volume": "V_R,critical [-]",
            "uncertainty": "uncertainty [-]", "kind": "kind", "status": "status",
            "reason": "reason", "solves": "solves", "wall_time": "wall time [s]"}
    exact = ("contact_angle", "bond", "volume", "uncertainty")
    return pd.DataFrame({label: [full_number(v) if name in exact
                                 else f"{v:.3g}" if name == "wall_time" and pd.notna(v)
                                 else _text(v) for v in table[name]]
                         for name, label in cols.items()})


def _fit_data(table):
    """The points a correlation is fitted on, and whether their uncertainties weight it."""
    ok = table[(table["status"] == "ok") & np.isfinite(table["volume"]) & (table["volume"] > 0)
               & (table["contact_angle"] < 90.0)]
    sigma = ok["uncertainty"].to_numpy(dtype=float)
    weighted = len(ok) > 0 and bool(np.all(np.isfinite(sigma) & (sigma > 0)))
    return ok, (sigma if weighted else None)


def _coefficient_table(full, restricted, level):
    rows = []
    for label, fit in (("fitted: A (cos theta)^a Bo^b", full),
                       ("force balance: Bo V = A (cos theta)^a", restricted)):
        ci = fit.interval(level)
        rows.append({
            "model": label, "A": estimate(fit.A, *ci["A"]), "a": estimate(fit.a, *ci["a"]),
            "b": "-1 (held)" if "b" in fit.fixed else estimate(fit.b, *ci["b"]),
            "points": str(fit.n_points), "dof": str(fit.dof),
            "chi2 / dof": f"{fit.reduced_chi2:.4g}"})
    rows.append({"model": "seed (Eq. 8; A from its point 3425)", "A": f"{SEED_PREFACTOR:.4g}",
                 "a": f"{SEED_EXPONENTS['a']:g}", "b": f"{SEED_EXPONENTS['b']:g}",
                 "points": "", "dof": "", "chi2 / dof": ""})
    return pd.DataFrame(rows)


def _comparison_table(c):
    rows = [{"test": "F-test, b free against b = -1", "full": f"F = {c.f_statistic:.4g}",
             "restricted": f"p = {c.p_value:.3g}", "prefers": c.preferred}]
    for name, values in (("AIC", c.aic), ("BIC", c.bic)):
        rows.append({"test": name, "full": f"{values['full']:.4g}",
                     "restricted": f"{values['restricted']:.4g}",
                     "prefers": "full" if values["restricted"] > values["full"]
                     else "restricted"})
    return pd.DataFrame(rows)


def _residual_table(full, restricted):
    d = full.data
    return pd.DataFrame({
        "theta [deg]": [full_number(x) for x in d["contact_angle"]],
        "Bo [-]": [full_number(x) for x in d["bond"]],
        "V_R,critical [-]": [full_number(x) for x in d["volume"]],
        "residual, fitted": [f"{x:+.3g}" for x in full.residuals],
        "residual, force balance": [f"{x:+.3g}" for x in restricted.residuals],
        "/ sigma, fitted": [f"{x:+.3g}" for x in full.normalized_residuals] if full.weighted
        else [""] * full.n_points})


def _correlation_blocks(table, level):
    ok, sigma = _fit_data(table)
    try:
        args = (ok["contact_angle"], ok["bond"], ok["volume"], sigma)
        full, restricted = fit_power_law(*args), fit_force_balance(*args)
    except ValueError as exc:
        return [f"No correlation fitted: {exc} ({len(ok)} usable points with theta < 90 deg)."]
    weights = ("weighted by each point's uncertainty (sigma of log V = sigma_V / V), the "
               "covariance scaled by the scatter about the fit" if sigma is not None else
               "unweighted (not every point has an uncertainty)")
    lo_t, hi_t = full.contact_angle_range
    lo_b, hi_b = full.bond_range
    comparison = compare_models(full, restricted)
    seed = compare_with_seed(full)
    return [
        f"Least squares on log V_R,critical over {full.n_points} points, {weights}; fitted "
        f"range theta {lo_t:g} to {hi_t:g} deg, Bo {lo_b:g} to {hi_b:g} (the correlation "
        f"warns outside it). Intervals at {level:.0%}.",
        Table("coefficients", _coefficient_table(full, restricted, level),
              "Coefficients with their intervals, beside the seed's Eq. 8"),
        "Against the seed: " + seed.verdict,
        "Force balance: " + comparison.verdict,
        Table("comparison", _comparison_table(comparison),
              "Model comparison: free Bo exponent (full) against b = -1 (restricted)"),
        Figure("fig7", figures.png(figures.detachment_figure(table, full, restricted)),
               "V_R,critical against theta per Bo (left; the seed's Fig. 7) and Bo V_R,critical "
               "(right), with the fitted correlation (solid), the force-balance fit (dashed) and "
               "4 pi / Bo (dotted)"),
        Figure("residuals", figures.png(figures.residual_figure(
            [("fitted A (cos theta)^a Bo^b", full), ("force balance, b = -1", restricted)])),
            "Residuals of log V_R,critical"),
        Table("residuals", _residual_table(full, restricted), "Residuals of log V_R,critical"),
    ]


def _detachment_section(frame, level):
    section = Section("Detachment volumes", "detachment")
    table = detachment_frame(frame)
    if table.empty:
        section.blocks.append("The store has no detachment points (task 'detach').")
        return section, table
    counts = table["status"].value_counts()
    section.blocks.append(
        f"{len(table)} points: " + ", ".join(f"{n} {s}" for s, n in counts.items()) + ". "
        "V_R,critical is the largest reduced volume V/r^3 a horizontal fiber holds at that "
        "contact angle and Bond number; 'kind' says how the branch of equilibria ends.")
    section.blocks.append(Table("detachment-table", detachment_pivot(table).reset_index(),
                                "V_R,critical +- its uncertainty, or how the point failed"))
    section.blocks.append(Table("detachment-points", _points_table(table),
                                "Every point (V_R,critical and uncertainty in full, as stored)"))
    section.blocks.extend(_correlation_blocks(table, level))
    return section, table


def _map_section(frame):
    maps = frame[frame["task"] == "map"] if len(frame) else frame
    if maps.empty:
        return None
    current = current_rows(maps)  # a point run again shows once, as its newest row
    superseded, maps = len(maps) - len(current), current
    section = Section("Morphology maps", "maps")
    data = pd.DataFrame({c: maps[c] if c in maps else None for c in
                         ("bond", "contact_angle", "curve", "value", "uncertainty", "kind",
                          "status", "reason")}).rename(columns={"value": "volume"})
    for c in ("bond", "contact_angle", "volume", "uncertainty"):
        data[c] = pd.to_numeric(data[c], errors="coerce")
    data = data.sort_values(["bond", "curve", "contact_angle"]).reset_index(drop=True)
    section.blocks.append(f"{len(data)} map points on {data['curve'].nunique()} curve(s) at "
                          f"{data['bond'].nunique()} Bond number(s)."
                          + (f" {superseded} older row(s) of the same angle and curve, "
                             "superseded by a later run, are not shown." if superseded else ""))
    section.blocks.append(Figure("maps", figures.png(figures.map_figure(data)),
                                 "Morphology-map curves: V_R against theta, per Bo"))
    shown = pd.DataFrame({
        "Bo [-]": [full_number(x) for x in data["bond"]],
        "theta [deg]": [full_number(x) for x in data["contact_angle"]],
        "curve": [_text(x) for x in data["curve"]],
        "V_R [-]": [full_number(x) for x in data["volume"]],
        "uncertainty [-]": [full_number(x) for x in data["uncertainty"]],
        "kind": [_text(x) for x in data["kind"]], "status": list(data["status"]),
        "reason": [_text(x) for x in data["reason"]]})
    section.blocks.append(Table("map-points", shown, "Every map point"))
    return section


def _provenance_section(store, frame, runs, detach):
    section = Section("Provenance", "provenance")
    here = machine()
    section.blocks.append(f"Report written {now()} by fiberdrop {package_version()} on "
                          f"{here['host']} ({here['platform']}, {here['cpus']} CPUs) from "
                          f"{os.path.abspath(store)}.")
    if len(frame):
        per_task = frame.groupby("task").agg(points=("status", "size"),
                                             wall=("wall_time", "sum"),
                                             typical=("wall_time", "median"))
        lines = [f"{t}: {int(r['points'])} points, {r['wall']:.1f} s of worker time (median "
                 f"{r['typical']:.3g} s per point)" for t, r in per_task.iterrows()]
        section.blocks.append("Computed: " + "; ".join(lines) + ".")
        versions = frame["version"].value_counts()
        section.blocks.append("Versions that computed the points: " + ", ".join(
            f"{v} ({n})" for v, n in versions.items()) + ". Hosts: " +
            ", ".join(sorted(frame["host"].dropna().unique())) + ".")
    if not detach.empty:
        settings = detach.groupby("tolerance", dropna=False).size()
        section.blocks.append("Detachment settings (relative tolerance of the located fold: "
                              "points): " + "; ".join(f"{t:g}: {n}" for t, n in
                                                     settings.items()) + ".")
    if len(runs):
        shown = pd.DataFrame({
            "run": runs["id"].astype(str), "task": runs["task"],
            "started": runs["started"], "finished": runs["finished"].fillna("(killed)"),
            "wall time [s]": [f"{x:.1f}" if pd.notna(x) else "" for x in runs["wall_time"]],
            "executor": runs["executor"], "stored": runs["stored"].fillna(-1).astype(int)
            .astype(str).replace("-1", ""),
            "interrupted": runs["interrupted"].map({1: "yes", 0: "no"}).fillna(""),
            "version": runs["version"], "host": runs["host"],
            "machine": [f"{p}, {c} CPUs, Python {py}, numpy {n}, numba {nb}" for p, c, py, n, nb
                        in zip(runs["platform"], runs["cpus"], runs["python"], runs["numpy"],
                               runs["numba"])]})
        section.blocks.append(Table("runs", shown, "Sweeps that wrote this store"))
    return section


def build_report(store, level=0.95):
    """The report's sections (see the module docstring).

    Raises
    ------
    ValueError
        When ``store`` is missing or not a sweep store, or ``level`` is not in (0, 1).
    """
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    frame = load(store)
    runs = load_runs(store)
    detachment, table = _detachment_section(frame, level)
    sections = [detachment]
    maps = _map_section(frame)
    if maps is not None:
        sections.append(maps)
    sections.append(_provenance_section(store, frame, runs, table))
    return sections


_CSS = ("body{font-family:sans-serif;max-width:75em;margin:2em auto;padding:0 1em;}"
        "table{border-collapse:collapse;margin:1em 0;font-size:90%;}"
        "td,th{border:1px solid #bbb;padding:0.2em 0.5em;text-align:left;}"
        "caption{font-weight:bold;text-align:left;padding:0.3em 0;}"
        "img{max-width:100%;}figcaption{font-size:90%;}")

TITLE = "fiberdrop report: detachment of drops from fibers"


def _html_table(t):
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.frame.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>"
                   for row in t.frame.itertuples(index=False))
    return (f'<table id="{t.id}"><caption>{html.escape(t.caption)}</caption>'
            f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")


def to_html(sections):
    """The report as one self-contained HTML page (figures as data: URIs)."""
    parts = [f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{TITLE}</title>"
             f"<style>{_CSS}</style></head><body><h1>{TITLE}</h1>"]
    for s in sections:
        parts.append(f'<section id="{s.id}"><h2>{html.escape(s.title)}</h2>')
        for b in s.blocks:
            if isinstance(b, Table):
                parts.append(_html_table(b))
            elif isinstance(b, Figure):
                data = base64.b64encode(b.png).decode("ascii")
                parts.append(f'<figure id="figure-{b.id}"><img alt="{html.escape(b.caption)}" '
                             f'src="data:image/png;base64,{data}"><figcaption>'
                             f"{html.escape(b.caption)}</figcaption></figure>")
            else:
                parts.append(f"<p>{html.escape(b)}</p>")
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _md_cell(v):
    return str(v).replace("|", "\\|").replace("\n", " ")


def to_markdown(sections, figure_files):
    """The report as Markdown; ``figure_files`` maps a figure's id to its file name."""
    lines = [f"# {TITLE}", ""]
    for s in sections:
        lines += [f"## {s.title}", ""]
        for b in s.blocks:
            if isinstance(b, Table):
                cols = list(b.frame.columns)
                lines += [f"**{b.caption}**", "",
                          "| " + " | ".join(_md_cell(c) for c in cols) + " |",
                          "|" + "---|" * len(cols)]
                lines += ["| " + " | ".join(_md_cell(v) for v in row) + " |"
                          for row in b.frame.itertuples(index=False)]
            elif isinstance(b, Figure):
                lines.append(f"![{b.caption}]({figure_files[b.id]})")
            else:
                lines.append(b)
            lines.append("")
    return "\n".join(lines)


def write_report(store, out, level=0.95):
    """Write ``out/report.html``, ``out/report.md`` and the Markdown's PNG figures.

    Parameters
    ----------
    store : str or os.PathLike
        An existing sweep store.
    out : str or os.PathLike
        Output folder (created when missing).
    level : float
        Confidence level of the intervals.

    Returns
    -------
    list of str
        The paths written: the HTML page, the Markdown file, then the figures.
    """
    sections = build_report(store, level)
    out = os.fspath(out)
    os.makedirs(out, exist_ok=True)
    figure_files, paths = {}, []
    for s in sections:
        for b in s.blocks:
            if isinstance(b, Figure):
                name = f"{b.id}.png"
                with open(os.path.join(out, name), "wb") as fh:
                    fh.write(b.png)
                figure_files[b.id] = name
                paths.append(os.path.join(out, name))
    html_path, md_path = os.path.join(out, "report.html"), os.path.join(out, "report.md")
    with open(html_path, "w", encoding="utf-8") as fh:
        fh.write(to_html(sections))
    with open(md_path, "w", encoding="utf-8") as fh:
        fh.write(to_markdown(sections, figure_files))
    return [html_path, md_path, *paths]
