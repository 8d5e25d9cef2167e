"""The flow benchmark's quick CPU run: row schema and errors within the stated bounds (times not asserted)."""

import math

from warpwater.bench import flow_bench


def test_flow_bench_quick():
    """Advection: float32 phases |theta| < ~700 rad cost ~4e-5 rad, bound 1e-3 A (measured ~3e-5).
    SOR: float32 vs float64 sweeps of the same problem, bound 1e-4 Q (measured ~2e-6)."""
    rows = flow_bench.run(device="cpu", repeats=1, quick=True)
    assert [r["case"] for r in rows] == ["advection", "stream_function"]
    for r in rows:
        assert r["area"] == "flow" and r["device"] == "cpu"
        assert r["ms"] > 0 and r["baseline_ms"] > 0 and math.isfinite(r["error"])
    assert rows[0]["error"] < 1e-3
    assert rows[1]["error"] < 1e-4 and rows[1]["converged"] and rows[1]["quality"] > 0
