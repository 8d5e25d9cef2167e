"""`warpwater bench foam` runs tiny on the CPU: the row schema, and the errors within their bounds.

Bounds: an advection step rounds each face value and cell update a few times in float32
(~4 u of f <= 1 plus the van Leer slope's ratio near a b = 0), 10 steps: 1e-5 absolute
(measured ~1e-6). Spray: the closed form in float64 leaves the float32 rounding of x0, v0 and of
positions of <= 100 m: 1e-5 m (the issue's bound is 1e-4 m over 2 s). Splats: the coverage of a
disc edge from float32 projections (~1e-5 px at 100 px) and float32 log / exp: 1e-5."""

import math

import pytest

from warpwater.bench import foam_bench, runner

REQUIRED = {"area", "case", "quality", "size", "device", "ms", "baseline", "baseline_ms", "speedup", "error",
            "error_metric"}


def test_foam_area_quick():
    rows = foam_bench.run(device="cpu", repeats=1, quick=True)
    assert {(r["case"], r["quality"]) for r in rows} == {("foam_step", 64), ("spray_step", 1000),
                                                          ("spray_step", 10000), ("splat_1080p", 1000),
                                                          ("splat_1080p", 10000)}
    for r in rows:
        assert REQUIRED <= set(r), (REQUIRED - set(r), r)
        assert r["area"] == "foam" and r["device"] == "cpu"
        assert r["ms"] > 0 and r["baseline_ms"] > 0 and math.isfinite(r["error"])
        assert r["speedup"] == pytest.approx(r["baseline_ms"] / r["ms"])
        assert "goal" not in r
        # splat: coverage from float32 projections of ~100 px (1e-5 px) and log / exp: 1e-5
        assert r["error"] < 1e-5, r
    spray = [r for r in rows if r["case"] == "spray_step"]
    assert all(0 < r["alive"] <= r["quality"] for r in spray)
    print(runner.format_table(rows))
    assert foam_bench.format_goals(rows) == ""
    assert "foam" in runner.AREAS
