"""The report of a sweep: statistics per controller, the paired FGDS-vs-CTM comparison and
figures, from the results file alone.

* Statistics per (backend, controller) over the runs that finished: median, p95 and worst.
  "p95" is the value 95 % of runs do at least as well as: the 95th percentile of an error
  or effort, the 5th percentile of the Theorem 1 margin (where lower is worse).
* FGDS beats CTM in a sample (on an axis) when its RMS tool-tip error is lower than CTM's
  on the same sample, backend and axis; an FGDS run that failed never beats, a CTM run
  that failed is beaten by a finished FGDS run. "All axes" = lower on X, Y and Z at once.
* Figures (PNG): error distributions per controller, tip error against each factor that
  varies, and the CTM/FGDS error ratio; plus one self-contained HTML page (images inline).
"""
from __future__ import annotations

import base64
import html
import math
from collections import Counter
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..control.registry import NAMES
from .box import FACTOR_BY_NAME, FACTORS
from .results import EXPERIMENT_FIELDS, duplicates, read_rows, unique_rows

AXES = "xyz"
#: (row field, label, display unit, SI → display factor, which end is worst).
METRICS = (
    ("rms_tip_x_m", "RMS tip error X", "mm", 1e3, "max"),
    ("rms_tip_y_m", "RMS tip error Y", "mm", 1e3, "max"),
    ("rms_tip_z_m", "RMS tip error Z", "mm", 1e3, "max"),
    ("rms_q1_rad", "RMS joint 1 error", "mrad", 1e3, "max"),
    ("rms_q2_rad", "RMS joint 2 error", "mrad", 1e3, "max"),
    ("rms_q3_m", "RMS joint 3 error", "mm", 1e3, "max"),
    ("peak_tau1_Nm", "peak |tau1|", "N·m", 1.0, "max"),
    ("peak_tau2_Nm", "peak |tau2|", "N·m", 1.0, "max"),
    ("peak_tau3_N", "peak |f3|", "N", 1.0, "max"),
    ("theorem1_margin_per_s", "Theorem 1 margin (min)", "1/s", 1.0, "min"),
)


def _stats(values: np.ndarray, worst: str) -> dict | None:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return None
    hi = worst == "max"
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95 if hi else 5)),
            "worst": float(values.max() if hi else values.min())}


def _controller_order(name: str):
    """The registry's laws first, in its order (the paper's), then any other name alphabetically."""
    known = NAMES
    return (known.index(name) if name in known else len(known), name)


def _tip(row) -> np.ndarray:
    return np.array([row[f"rms_tip_{a}_m"] for a in AXES])


def compare(rows: list[dict], a: str = "fgds", b: str = "ctm") -> dict | None:
    """Paired comparison of controller ``a`` against ``b`` on the samples both ran."""
    ra = {r["sample"]: r for r in rows if r["controller"] == a}
    rb = {r["sample"]: r for r in rows if r["controller"] == b}
    paired = sorted(ra.keys() & rb.keys())
    if not paired:
        return None
    wins: dict[str, list[bool]] = {k: [] for k in (*AXES, "all")}
    ratios = []
    for s in paired:
        if ra[s]["failed"]:
            win = np.zeros(3, bool)
        elif rb[s]["failed"]:
            win = np.ones(3, bool)
        else:
            ea, eb = _tip(ra[s]), _tip(rb[s])
            win = ea < eb
            ratios.append(eb / ea)
        for k, w in zip(AXES, win):
            wins[k].append(bool(w))
        wins["all"].append(bool(win.all()))
    n = len(paired)
    table = np.array(ratios).reshape(-1, 3)
    out = {"controllers": [a, b], "paired": n,
           "beats": {k: sum(v) for k, v in wins.items()},
           "fraction": {k: sum(v) / n for k, v in wins.items()},
           "every_sample": all(wins["all"]),
           "not_beaten": [s for s, w in zip(paired, wins["all"]) if not w]}
    if len(table):
        out["error_ratio"] = {stat: dict(zip(AXES, map(float, fn(table, axis=0))))
                              for stat, fn in (("min", np.min), ("median", np.median))}
    return out


def summarize(rows: list[dict]) -> dict:
    """The report's numbers (SI units), JSON-ready."""
    if not rows:
        raise ValueError("no finished runs to report")
    out: dict = {"runs": len(rows), "failed": sum(r["failed"] for r in rows)}
    out["experiment"] = {f: rows[0][f] for f in EXPERIMENT_FIELDS}
    out["samples"] = len({r["sample"] for r in rows})
    out["factors"] = {}
    for f in FACTORS:
        vals = [r[f.name] for r in rows]
        if min(vals) < max(vals):
            out["factors"][f.name] = {"min": min(vals), "max": max(vals), "unit": f.unit}
    out["backends"] = {}
    for backend in sorted({r["backend"] for r in rows}):
        brows = [r for r in rows if r["backend"] == backend]
        groups = {}
        for ctl in sorted({r["controller"] for r in brows}, key=_controller_order):
            crows = [r for r in brows if r["controller"] == ctl]
            groups[ctl] = {"runs": len(crows), "failed": sum(r["failed"] for r in crows), "metrics": {}}
            for field, _, _, _, worst in METRICS:
                finished = np.array([r[field] for r in crows if not r["failed"]], dtype=float)
                st = _stats(finished, worst)
                if st is not None:
                    groups[ctl]["metrics"][field] = st
        out["backends"][backend] = {"controllers": groups, "fgds_vs_ctm": compare(brows)}
    out["failure_reasons"] = dict(Counter(r["reason"] for r in rows if r["failed"]).most_common(10))
    return out


def claim(cmp: dict) -> str:
    """The FGDS-vs-CTM sentence of the report, from the comparison's counts."""
    n, b = cmp["paired"], cmp["beats"]
    axes = ", ".join(f"{a.upper()} {b[a]}/{n}" for a in AXES)
    verdict = "in every sample" if cmp["every_sample"] else f"not in samples {cmp['not_beaten'][:20]}"
    return (f"FGDS beats CTM (lower RMS tool-tip error) on all three axes in {b['all']} of {n} paired "
            f"samples ({100 * cmp['fraction']['all']:.1f} %): {verdict}; per axis {axes}")


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _table_rows(groups: dict):
    """(label, unit, [cells per controller × (median, p95, worst)]) per metric, display units."""
    for field, label, unit, scale, _ in METRICS:
        cells = []
        for g in groups.values():
            st = g["metrics"].get(field)
            cells += [_fmt(st[k] * scale) for k in ("median", "p95", "worst")] if st else ["-"] * 3
        if any(c != "-" for c in cells):
            yield label, unit, cells


def format_text(summary: dict, source: str = "") -> str:
    """The summary as plain-text tables."""
    e = summary["experiment"]
    lines = [f"{source}: {summary['runs']} runs ({summary['failed']} failed) of {summary['samples']} samples; "
             f"seed {e['seed']}, box {e['box_hash']}, {e['duration_s']:g} s runs at {e['period_s'] * 1e3:g} ms"]
    for backend, b in summary["backends"].items():
        groups = b["controllers"]
        lines.append("")
        heads = [f"{c} ({g['runs']} runs, {g['failed']} failed)" for c, g in groups.items()]
        lines.append(f"{backend + ' backend':<30}" + "".join(f"{h:>30}" for h in heads))
        lines.append(f"{'':<30}" + f"{'median':>10}{'p95':>10}{'worst':>10}" * len(groups))
        for label, unit, cells in _table_rows(groups):
            name = f"{label} [{unit}]"
            lines.append(f"{name:<30}" + "".join(f"{c:>10}" for c in cells))
        if b["fgds_vs_ctm"]:
            lines.append(claim(b["fgds_vs_ctm"]))
            r = b["fgds_vs_ctm"].get("error_ratio")
            if r:
                lines.append("CTM/FGDS error ratio: min " + ", ".join(f"{a.upper()} {r['min'][a]:.2f}x" for a in AXES)
                             + "; median " + ", ".join(f"{a.upper()} {r['median'][a]:.2f}x" for a in AXES))
    if summary["failure_reasons"]:
        lines.append("")
        lines.append("failures:")
        lines += [f"  {n} x {reason}" for reason, n in summary["failure_reasons"].items()]
    return "\n".join(lines)


# -- figures --------------------------------------------------------------------------------
def _groups(rows):
    """{label: finished rows}: label is the controller, with the backend when there are several."""
    several = len({r["backend"] for r in rows}) > 1
    out: dict = {}
    for r in rows:
        if not r["failed"]:
            out.setdefault(f"{r['controller']} ({r['backend']})" if several else r["controller"], []).append(r)
    return dict(sorted(out.items(), key=lambda kv: _controller_order(kv[0].split(" ")[0])))


def _fig_distribution(groups, path):
    fig = Figure(figsize=(12, 4), constrained_layout=True)
    for j, ax in enumerate(fig.subplots(1, 3)):
        data = [[r[f"rms_tip_{AXES[j]}_m"] * 1e3 for r in g] for g in groups.values()]
        ax.boxplot(data, whis=(5, 95))
        ax.set_xticks(range(1, len(groups) + 1), list(groups))
        ax.set_yscale("log")
        ax.set_title(f"RMS tool-tip error {AXES[j].upper()}")
        ax.set_ylabel("mm")
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle("Error distribution per controller (box: quartiles, whiskers: 5-95 %)")
    fig.savefig(path, dpi=100)


def _fig_factors(groups, factors, path):
    n = len(factors)
    cols = min(3, n)
    fig = Figure(figsize=(4.2 * cols, 3.4 * math.ceil(n / cols)), constrained_layout=True)
    axes = np.atleast_1d(fig.subplots(math.ceil(n / cols), cols)).ravel()
    for ax, name in zip(axes, factors):
        for label, g in groups.items():
            ax.scatter([r[name] for r in g], [np.linalg.norm(_tip(r)) * 1e3 for r in g], s=10, alpha=0.7, label=label)
        ax.set_yscale("log")
        ax.set_xlabel(f"{name} [{FACTOR_BY_NAME[name].unit}]")
        ax.set_ylabel("‖RMS tip error‖ [mm]")
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend()
    fig.suptitle("Tool-tip error (norm of the X, Y, Z RMS errors) against each uncertainty factor")
    fig.savefig(path, dpi=100)


def _fig_ratio(rows, path):
    fg = {r["sample"]: r for r in rows if r["controller"] == "fgds" and not r["failed"]}
    ct = {r["sample"]: r for r in rows if r["controller"] == "ctm" and not r["failed"]}
    ratio = np.array([_tip(ct[s]) / _tip(fg[s]) for s in sorted(fg.keys() & ct.keys())])
    fig = Figure(figsize=(6, 4), constrained_layout=True)
    ax = fig.subplots()
    bins = np.geomspace(min(ratio.min(), 0.9), max(ratio.max(), 1.1), 30)
    for j, a in enumerate(AXES):
        ax.hist(ratio[:, j], bins=bins.tolist(), histtype="step", lw=1.5, label=a.upper())
    ax.axvline(1.0, color="k", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("CTM / FGDS RMS tip error (> 1: FGDS better)")
    ax.set_ylabel("samples")
    ax.set_title("Paired CTM / FGDS RMS tool-tip error, per sample and axis")
    ax.legend()
    fig.savefig(path, dpi=100)


def write_figures(rows: list[dict], summary: dict, out_dir) -> list[Path]:
    """The PNG figures of the report in ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    groups = _groups(rows)
    if not groups:
        return []
    paths = [out_dir / "error_distribution.png"]
    _fig_distribution(groups, paths[-1])
    if summary["factors"]:
        paths.append(out_dir / "error_vs_factors.png")
        _fig_factors(groups, list(summary["factors"]), paths[-1])
    # The ratio figure pools one backend's pairs; with several it would mix them.
    finished = [r for r in rows if not r["failed"]]
    if len(summary["backends"]) == 1 and {"fgds", "ctm"} <= {r["controller"] for r in finished}:
        paths.append(out_dir / "ratio_ctm_over_fgds.png")
        _fig_ratio(finished, paths[-1])
    return paths


def write_html(summary: dict, figures: list[Path], path, source: str = "") -> None:
    """One self-contained page: tables, the FGDS-vs-CTM sentence and the figures inline."""
    esc = html.escape
    e = summary["experiment"]
    parts = [f"<h1>Sweep report: {esc(source)}</h1>",
             f"<p>{summary['runs']} runs ({summary['failed']} failed) of {summary['samples']} samples; seed "
             f"{e['seed']}, box {esc(e['box_hash'])}, {e['duration_s']:g} s runs at {e['period_s'] * 1e3:g} ms.</p>"]
    if summary["factors"]:
        parts.append("<h2>Uncertainty factors (sampled range)</h2><table><tr><th>factor</th><th>min</th><th>max</th>"
                     "<th>unit</th><th>meaning</th></tr>")
        parts += [f"<tr><td>{n}</td><td>{_fmt(f['min'])}</td><td>{_fmt(f['max'])}</td><td>{esc(f['unit'])}</td>"
                  f"<td>{esc(FACTOR_BY_NAME[n].doc)}</td></tr>" for n, f in summary["factors"].items()]
        parts.append("</table>")
    for backend, b in summary["backends"].items():
        groups = b["controllers"]
        parts.append(f"<h2>{esc(backend)} backend</h2>")
        if b["fgds_vs_ctm"]:
            parts.append(f"<p class='claim'><b>{esc(claim(b['fgds_vs_ctm']))}</b></p>")
        parts.append("<table><tr><th rowspan='2'>metric</th>" + "".join(
            f"<th colspan='3'>{esc(c)} ({g['runs']} runs, {g['failed']} failed)</th>" for c, g in groups.items())
            + "</tr><tr>" + "<th>median</th><th>p95</th><th>worst</th>" * len(groups) + "</tr>")
        for label, unit, cells in _table_rows(groups):
            parts.append(f"<tr><td>{esc(label)} [{esc(unit)}]</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append("</table>")
    if summary["failure_reasons"]:
        parts.append("<h2>Failures</h2><ul>" + "".join(
            f"<li>{n} × {esc(reason)}</li>" for reason, n in summary["failure_reasons"].items()) + "</ul>")
    for fig in figures:
        data = base64.b64encode(Path(fig).read_bytes()).decode("ascii")
        parts.append(f"<h2>{esc(fig.stem.replace('_', ' '))}</h2><img alt='{esc(fig.stem)}' "
                     f"src='data:image/png;base64,{data}'>")
    style = ("body{font-family:sans-serif;max-width:1300px;margin:2em auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}td:first-child{text-align:left}"
             "img{max-width:100%}.claim{font-size:1.1em}")
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Sweep report</title><style>{style}</style>"
            f"</head><body>{''.join(parts)}</body></html>\n")
    Path(path).write_text(page, encoding="utf-8")


def report(results, out_dir) -> tuple[dict, list[Path]]:
    """Summarise ``results`` (a sweep CSV); write the PNGs and ``report.html`` to ``out_dir``.

    Returns the summary and the written files (figures first, the HTML page last). Rows
    that repeat a run (same sample, controller and backend: a file two sweeps appended to
    at once) are counted in ``summary["duplicate_rows"]`` and left out, the first of each
    run kept."""
    rows, truncated = read_rows(results)
    if not rows:
        raise ValueError(f"{results}: no finished runs")
    extra = duplicates(rows)
    summary = summarize(unique_rows(rows) if extra else rows)
    summary["truncated_last_line"] = truncated
    summary["duplicate_rows"] = len(extra)
    rows = unique_rows(rows) if extra else rows
    figures = write_figures(rows, summary, out_dir)
    page = Path(out_dir) / "report.html"
    write_html(summary, figures, page, source=str(results))
    return summary, [*figures, page]
