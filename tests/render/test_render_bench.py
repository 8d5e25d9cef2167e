"""The render benchmark's float64 reference agrees with the renderer (quick sizes)."""

import numpy as np

from warpwater.bench.render_bench import run


def test_render_bench_rows_and_accuracy():
    rows = run("cpu", repeats=1, quick=True)
    keys = {"area", "case", "quality", "size", "device", "ms", "baseline", "baseline_ms", "speedup", "error",
            "error_metric", "floor_ms"}
    assert all(keys <= set(r) for r in rows)
    flat = {r["quality"]: r for r in rows if r["case"] == "flat"}
    # with >= 1 bounce the renderer traces exactly the analytic paths: float32 rounding only
    assert flat[1]["error"] < 1e-3 and flat[2]["error"] < 1e-3
    # with 0 bounces the refracted floor is replaced by the in-scatter estimate
    assert flat[0]["error"] > 0.1
    assert all(np.isfinite(r["ms"]) and r["ms"] > 0 for r in rows)
    assert any(r["case"] == "ocean_refit" for r in rows)
