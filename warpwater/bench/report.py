"""Turn `warpwater bench --json` result files into docs/performance.md tables (and charts).

    python -m warpwater.bench.report cpu.json gpu.json --out docs/performance.md

Each JSON file is the list of rows written by :func:`warpwater.bench.runner.run_bench`, with an
optional ``meta`` row (``{"meta": {...}}``) naming the device and date. Charts are drawn with
matplotlib when it is installed: time vs error per area on log axes, one panel per error
definition and device (:func:`error_groups`: a row's ``error`` under its ``error_metric`` and,
where present, its ``error_gt`` under ``error_gt_metric``, the distance to a path-traced ground
truth), the metric's short form on the x axis, each line one series (:func:`series`) ordered by
quality, the panel's Pareto front dashed; rows without a real error (None, NaN, a metric that
says "none", "timing" or "placeholder", or ``error_placeholder``) are left off the charts and
marked "n/a" in the tables (whose ground-truth cell adds Mitsuba's noise floor and the ray-traced
frame's own distance where a row has them). And cost vs problem size per area with the fitted growth exponent p
of ms ~ size^p per case (the size is the row's ``size`` where it varies within a case, else its
``quality``).
"""

import argparse
import json
import math
import os
from collections import defaultdict

from ..core import WarpwaterError, atomic_output


def load_rows(paths):
    rows, metas = [], []
    for path in paths:
        try:
            with open(path) as f:
                data = json.load(f)
        except (OSError, ValueError) as exc:
            raise WarpwaterError(f"bench results {path!r} cannot be read: {exc}") from None
        for r in data:
            if "meta" in r:
                metas.append(r["meta"])
            else:
                rows.append(r)
    return rows, metas


PLACEHOLDER_WORDS = ("none", "timing", "placeholder")
"""A metric whose text starts with (or contains, for "placeholder") one of these carries no
measured error (e.g. "none (timing only; ...)", "timing; error 0 = finite state")."""


def real_error(value, metric, placeholder=False) -> bool:
    """True when ``value`` is a measured error: a finite number >= 0 under a metric that is not a
    placeholder (PLACEHOLDER_WORDS) and not flagged ``placeholder``."""
    if placeholder or value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if not math.isfinite(value) or value < 0:
        return False
    m = (metric or "").strip().lower()
    return bool(m) and not m.startswith(PLACEHOLDER_WORDS[:2]) and "placeholder" not in m


def row_errors(r) -> list[tuple[str, float]]:
    """[(metric, error)] of a row: ``error`` under ``error_metric`` and ``error_gt`` under
    ``error_gt_metric``, each only where it is a real error (:func:`real_error`)."""
    out = []
    if real_error(r.get("error"), r.get("error_metric"), r.get("error_placeholder", False)):
        out.append((r["error_metric"], float(r["error"])))
    if real_error(r.get("error_gt"), r.get("error_gt_metric")):
        out.append((r["error_gt_metric"], float(r["error_gt"])))
    return out


def error_groups(rows) -> dict[str, list[tuple[dict, float]]]:
    """{metric: [(row, error)]} in first-seen order: every chart panel plots one of these, so one
    error definition (rows without a real error are in none)."""
    groups: dict[str, list] = {}
    for r in rows:
        for metric, e in row_errors(r):
            groups.setdefault(metric, []).append((r, e))
    return groups


def series(points) -> dict[tuple, list[tuple[dict, float]]]:
    """Split [(row, error)] into lines: key (case, device), plus the row's size where the case
    has several qualities at one size (e.g. bounces at two image sizes); each line sorted by
    quality (then size). Only points of one series are ever joined."""
    by_case = defaultdict(list)
    for r, e in points:
        by_case[(r["case"], r["device"])].append((r, e))
    out = {}
    for key, pts in by_case.items():
        per_size = defaultdict(set)
        for r, _ in pts:
            per_size[r.get("size")].add(r.get("quality"))
        split = any(len(q) > 1 for q in per_size.values()) and len(per_size) > 1
        for r, e in pts:
            out.setdefault(key + ((r.get("size"),) if split else ()), []).append((r, e))
    for k in out:
        out[k].sort(key=lambda p: (_num_key(p[0].get("quality")), _num_key(p[0].get("size"))))
    return out


def _num_key(x):
    return (0, float(x), "") if isinstance(x, (int, float)) else (1, 0.0, str(x))


def short_metric(metric: str, limit: int = 60) -> str:
    """The metric's formula without its parenthesised remark, at most ``limit`` characters."""
    m = metric.strip()
    cut = m.find(" (")
    if cut > 0:
        m = m[:cut]
    return m if len(m) <= limit else m[:limit - 3] + "..."


def growth(rows):
    """{(case, device): (x name, [(x, ms)], p)} for every case whose size (else quality) varies;
    p = log-log least-squares slope of ms vs x (the fitted growth exponent, ms ~ x^p)."""
    groups = defaultdict(list)
    for r in rows:
        groups[(r["case"], r["device"])].append(r)
    out = {}
    for key, g in groups.items():
        by_size = len({r["size"] for r in g}) > 1
        xkey = "size" if by_size else "quality"
        xname = "size" if by_size else g[0].get("quality_name", "quality")
        pts = {}
        for r in g:
            x = r.get(xkey)
            if isinstance(x, (int, float)) and x > 0 and r["ms"] > 0:
                pts.setdefault(x, r["ms"])  # the first row at each x
        pts = sorted(pts.items())
        if len(pts) < 2:
            continue
        lx = [math.log(x) for x, _ in pts]
        ly = [math.log(m) for _, m in pts]
        mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
        den = sum((a - mx) ** 2 for a in lx)
        out[key] = (xname, pts, sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / den)
    return out


def markdown(rows, metas, chart_names=(), notes=()) -> str:
    lines = ["# Performance", "",
             "Generated by `python -m warpwater.bench.report` from `warpwater bench --json` runs. Times are",
             "medians after warm-up with the device synchronised; `speedup` = baseline ms / warpwater ms, the",
             "baseline measured in the same run on the same machine; `error` is against the area's reference;",
             "`error vs ground truth` (where a table has it) against Mitsuba 3's path-traced image of the same",
             "scene (warpwater.bench.mitsuba_reference). Each chart panel plots one error definition [eN].",
             ""]
    seen = set()
    for m in metas:
        key = (m.get("device"), m.get("device_name"), m.get("date"), m.get("warp"))
        if key in seen:
            continue
        seen.add(key)
        lines.append(f"- run: {m.get('device_name', m.get('device'))} ({m.get('device')}), {m.get('date')}, "
                     f"warp {m.get('warp')}, {m.get('notes', '')}".rstrip(", "))
    lines.append("")
    for note in notes:
        lines += [note, ""]
    by_area = defaultdict(list)
    for r in rows:
        by_area[r["area"]].append(r)
    for area, area_rows in by_area.items():
        baselines = list(dict.fromkeys(r["baseline"] for r in area_rows))
        metrics = _metrics(area_rows)
        gt = any("error_gt_metric" in r for r in area_rows)
        lines += [f"## {area}", ""]
        lines += [f"- baseline [b{k + 1}]: {b}" for k, b in enumerate(baselines)]
        lines += [f"- error [e{k + 1}]: {m}" for k, m in enumerate(metrics)]
        head = "| case | quality | size | device | ms | baseline ms | speedup | error |"
        rule = "| --- | ---: | ---: | --- | ---: | ---: | ---: | ---: |"
        if gt:
            head, rule = head + " error vs ground truth |", rule + " ---: |"
        lines += ["", head, rule]
        missing = 0
        for r in area_rows:
            b = baselines.index(r["baseline"]) + 1
            cell = _error_cell(r.get("error"), r["error_metric"], metrics, r.get("error_placeholder", False))
            missing += cell.startswith("n/a")
            line = (f"| {r['case']} | {r['quality']} | {r['size']} | {r['device']} | {r['ms']:.3f} | "
                    f"{r['baseline_ms']:.3f} [b{b}] | {r['speedup']:.2f} | {cell} |")
            if gt:
                if real_error(r.get("error_gt"), r.get("error_gt_metric")):
                    line += f" {_error_cell(r['error_gt'], r['error_gt_metric'], metrics)}{_gt_extras(r)} |"
                else:
                    line += f" {r.get('error_gt_note') or 'n/a'} |"
            lines.append(line)
        lines.append("")
        if missing:
            lines += [f"n/a: {missing} row(s) carry no measured error (timing only or a placeholder); "
                      "the charts leave them off.", ""]
        chart = f"performance_{area}.png"
        if chart in chart_names:
            lines += [f"![{area}: time vs error, one panel per error definition]({chart})", ""]
        g = growth(area_rows)
        if g:
            lines += ["Cost growth (ms ~ x^p, log-log fit):", "", "| case | device | x | range | p |",
                      "| --- | --- | --- | --- | ---: |"]
            for (case, device), (xname, pts, p) in g.items():
                lines.append(f"| {case} | {device} | {xname} | {pts[0][0]:g}..{pts[-1][0]:g} | {p:.2f} |")
            lines.append("")
        chart = f"performance_{area}_growth.png"
        if chart in chart_names:
            lines += [f"![{area}: cost vs size]({chart})", ""]
    return "\n".join(lines) + "\n"


def _metrics(rows) -> list[str]:
    """Every error definition of ``rows`` (``error_metric`` and ``error_gt_metric``), first-seen order:
    [e1], [e2], ... in the tables and chart labels."""
    return list(dict.fromkeys([r["error_metric"] for r in rows] +
                              [r["error_gt_metric"] for r in rows if r.get("error_gt_metric")]))


def _gt_extras(r) -> str:
    """Mitsuba's noise floor and the ray-traced frame's own distance to the ground truth, where a row has them."""
    out = [f"{label} {r[k]:.1e}" for k, label in (("error_gt_noise", "noise"), ("error_gt_raytraced", "ray-traced"))
           if isinstance(r.get(k), (int, float)) and math.isfinite(r[k])]
    return f" ({', '.join(out)})" if out else ""


def _error_cell(value, metric, metrics, placeholder=False) -> str:
    tag = f" [e{metrics.index(metric) + 1}]" if metric in metrics else ""
    if not real_error(value, metric, placeholder):
        return "n/a" + tag
    return f"{value:.2e}{tag}"


def _pareto(points):
    """Points (error, ms) that no other point beats in both."""
    front, best = [], float("inf")
    for e, ms in sorted(points):
        if ms < best:
            front.append((e, ms))
            best = ms
    return front


def _error_label(tag, metric, width=60) -> str:
    """x label of a time-vs-error panel: the tag and the metric's formula (:func:`short_metric`,
    up to 120 characters, so "... vs <reference>" is kept), wrapped onto lines of ``width``."""
    import textwrap

    return "\n".join(textwrap.wrap(f"error {tag}: {short_metric(metric, 120)}", width))


def _log_axes(ax, xlabel, title):
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("time [ms]")
    ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def _save(fig, path, plt):
    fig.tight_layout()
    with atomic_output(path, "chart") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def charts(rows, out_dir):
    """Per area: time vs error (one panel per error definition and device, each with its own
    Pareto front; :func:`error_groups`, :func:`series`) and cost vs size."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    written = []
    by_area = defaultdict(list)
    for r in rows:
        by_area[r["area"]].append(r)
    for area, area_rows in by_area.items():
        devices = list(dict.fromkeys(r["device"] for r in area_rows))
        cases = list(dict.fromkeys(r["case"] for r in area_rows))
        # tab20's dark shades first, then the light ones: neighbouring cases get distinct hues
        color = {c: plt.cm.tab20((2 * k) % 20 + (2 * k // 20) % 2) for k, c in enumerate(cases)}
        groups = error_groups(area_rows)
        metrics = _metrics(area_rows)
        if groups:
            fig, axes = plt.subplots(len(groups), len(devices), figsize=(5.2 * len(devices), 4 * len(groups)),
                                     squeeze=False)
            for row_axes, (metric, points) in zip(axes, groups.items()):
                tag = f"[e{metrics.index(metric) + 1}]"
                for ax, device in zip(row_axes, devices):
                    pts = [(r, e) for r, e in points if r["device"] == device]
                    seen = defaultdict(int)  # lines of one case so far: marker and dash tell them apart
                    for key, line in series(pts).items():
                        label = key[0] if len(key) == 2 else f"{key[0]} (size {key[2]})"
                        style = ("o-", "s--", "^:", "d-.")[seen[key[0]] % 4]
                        seen[key[0]] += 1
                        ax.plot([max(e, 1e-12) for _, e in line], [r["ms"] for r, _ in line], style,
                                color=color[key[0]], label=label)
                    if pts:
                        ax.plot(*zip(*_pareto([(max(e, 1e-12), r["ms"]) for r, e in pts])), "k--", lw=1,
                                label="Pareto front")
                    noise = [r["error_gt_noise"] for r, _ in pts if metric == r.get("error_gt_metric")
                             and real_error(r.get("error_gt_noise"), metric)]
                    if noise:  # the ground truth's own noise in this metric: errors below it are not resolved
                        ax.axvline(sorted(noise)[len(noise) // 2], color="0.5", ls=":", lw=1,
                                   label="ground-truth noise floor")
                    _log_axes(ax, _error_label(tag, metric), f"{area} on {device}: time vs error")
            written.append(_save(fig, os.path.join(out_dir, f"performance_{area}.png"), plt))
        g = growth(area_rows)
        if g:
            fig, axes = plt.subplots(1, len(devices), figsize=(5.2 * len(devices), 4), squeeze=False)
            for ax, device in zip(axes[0], devices):
                for (case, dev), (xname, pts, p) in g.items():
                    if dev == device:
                        ax.plot([x for x, _ in pts], [m for _, m in pts], "o-", color=color[case],
                                label=f"{case} vs {xname}: p = {p:.2f}")
                _log_axes(ax, "problem size (per case)", f"{area} on {device}: cost vs size")
            written.append(_save(fig, os.path.join(out_dir, f"performance_{area}_growth.png"), plt))
    return written


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", nargs="+", help="JSON files from `warpwater bench --json`")
    p.add_argument("--out", default="docs/performance.md")
    p.add_argument("--note", action="append", default=[], help="a paragraph to print under the run list")
    args = p.parse_args(argv)
    rows, metas = load_rows(args.results)
    written = charts(rows, os.path.dirname(os.path.abspath(args.out)))
    with atomic_output(args.out, "--out") as tmp:
        with open(tmp, "w") as f:
            f.write(markdown(rows, metas, {os.path.basename(w) for w in written}, args.note))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
