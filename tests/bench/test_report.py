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
