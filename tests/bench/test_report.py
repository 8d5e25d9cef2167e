"""`python -m warpwater.bench.report`: tables, the fitted growth exponent and the charts."""

import json

import pytest

from warpwater.bench import report


def rows(rng, p):
    sizes = [64, 128, 256, 512]
    c = rng.uniform(1e-5, 1e-3)
    return [{"area": "ocean", "case": "fft", "quality": n, "quality_name": "N", "size": n * n, "device": "cpu",
             "ms": c * (n * n) ** p, "baseline": "b", "baseline_ms": 1.0, "speedup": 1.0 / (c * (n * n) ** p),
             "error": 1e-6 * n, "error_metric": "e"} for n in sizes]


def test_growth_exponent(rng):
    p = rng.uniform(0.5, 2.0)
    g = report.growth(rows(rng, p))
    (xname, pts, fitted), = g.values()
    assert xname == "size" and len(pts) == 4
    assert fitted == pytest.approx(p, rel=1e-9)  # exact power law: the log-log fit is exact


def test_report_main(tmp_path, rng):
    src = tmp_path / "cpu.json"
    src.write_text(json.dumps(rows(rng, 1.0) + [{"meta": {"device": "cpu", "date": "d", "warp": "w"}}]))
    out = tmp_path / "perf.md"
    report.main([str(src), "--out", str(out)])
    text = out.read_text()
    assert "## ocean" in text and "Cost growth" in text and "| fft | cpu | size | 4096..262144 | 1.00 |" in text
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return
    assert (tmp_path / "performance_ocean.png").exists() and (tmp_path / "performance_ocean_growth.png").exists()


A = "max |L - L_ref| / mean(L_ref) (pixels >= 1 mm from a checker edge)"
B = "mean |L - L_raytraced| (linear radiance, all pixels)"
GT = "mean |L - L_mitsuba| / mean L_mitsuba (water pixels)"


def render_rows(rng):
    """Render-area rows with two error definitions, a ground-truth error on some, and three rows
    without a real error (None, a 'none (timing only)' metric, a flagged placeholder 1.0)."""
    def row(case, quality, size, err, metric, **extra):
        ms = float(rng.uniform(0.1, 10.0))
        return {"area": "render", "case": case, "quality": quality, "quality_name": "q", "size": size,
                "device": "cpu", "ms": ms, "baseline": "b", "baseline_ms": 1.0, "speedup": 1.0 / ms,
                "error": err, "error_metric": metric, **extra}

    rows = [row("flat", b, s, float(rng.uniform(1e-4, 1.0)), A) for s in (14400, 57600) for b in (2, 0, 1)]
    rows += [row("refl_ssr", w, w * w // 2, float(rng.uniform(1e-3, 1e-1)), B,
                 error_gt=float(rng.uniform(1e-3, 1e-1)), error_gt_metric=GT) for w in (320, 160)]
    rows += [row("refl_planar", 160, 12800, float(rng.uniform(1e-3, 1e-1)), B, error_gt=None, error_gt_metric=GT)]
    rows += [row("timing", 1, 1, 0.0, "none (timing only)"), row("fft", 8, 64, None, B),
             row("volume_fog", 1, 64, 1.0, B, error_placeholder=True)]
    return rows


def test_error_groups_one_definition_each(rng):
    rows = render_rows(rng)
    groups = report.error_groups(rows)
    assert list(groups) == [A, B, GT]
    assert [r["case"] for r, _ in groups[A]] == ["flat"] * 6
    assert {r["case"] for r, _ in groups[B]} == {"refl_ssr", "refl_planar"}
    assert [r["case"] for r, _ in groups[GT]] == ["refl_ssr", "refl_ssr"]  # refl_planar's error_gt is None
    assert all(e == r["error_gt"] for r, e in groups[GT])
    # flat: bounces at two image sizes -> one line per size, ordered by quality
    lines = report.series(groups[A])
    assert sorted(lines) == [("flat", "cpu", 14400), ("flat", "cpu", 57600)]
    for key, line in lines.items():
        assert [r["quality"] for r, _ in line] == [0, 1, 2] and {r["size"] for r, _ in line} == {key[2]}
    # refl_ssr: size follows the quality (width): one line, ordered by width
    (key, line), = report.series(groups[GT]).items()
    assert key == ("refl_ssr", "cpu") and [r["quality"] for r, _ in line] == [160, 320]
    assert report.short_metric(A) == "max |L - L_ref| / mean(L_ref)"


def test_report_marks_missing_errors(tmp_path, rng):
    src = tmp_path / "cpu.json"
    src.write_text(json.dumps(render_rows(rng)))
    out = tmp_path / "perf.md"
    report.main([str(src), "--out", str(out)])
    text = out.read_text()
    assert "error vs ground truth" in text and f"- error [e4]: {GT}" in text
    table = [ln for ln in text.splitlines() if ln.startswith("| timing") or ln.startswith("| fft")
             or ln.startswith("| volume_fog")]
    assert len(table) == 3 and all("| n/a [e" in ln for ln in table)
    assert "n/a: 3 row(s) carry no measured error" in text


def test_chart_panels_and_labels(tmp_path, rng, monkeypatch):
    """One chart panel per error definition (3 here), its x label naming that definition."""
    pytest.importorskip("matplotlib")
    labels = {}
    real_save = report._save

    def recording(fig, path, plt):
        labels[path] = [ax.get_xlabel() for ax in fig.axes]
        return real_save(fig, path, plt)

    monkeypatch.setattr(report, "_save", recording)
    report.charts(render_rows(rng), str(tmp_path))
    err = labels[str(tmp_path / "performance_render.png")]
    assert err == ["error [e1]: max |L - L_ref| / mean(L_ref)", "error [e2]: mean |L - L_raytraced|",
                   "error [e4]: mean |L - L_mitsuba| / mean L_mitsuba"]


def test_long_error_label_keeps_its_reference():
    """A metric longer than a line (the dynamic rows': 67 characters) is wrapped, not cut, so the
    label still says what the error is measured against; short ones stay on one line as they were."""
    m = "relative L2 of h after 20 steps vs float64 numpy of the same solver"
    label = report._error_label("[e1]", m)
    assert " ".join(label.split("\n")) == f"error [e1]: {m}" and label.count("\n") == 1
    assert report._error_label("[e2]", "mean |L - L_raytraced|") == "error [e2]: mean |L - L_raytraced|"
