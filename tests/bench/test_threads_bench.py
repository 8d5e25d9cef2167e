"""`warpwater.bench.threads_bench` on tiny sizes: its rows, and 1 vs 2 threads equal (error 0)."""

import pytest

from warpwater import cpu_threads
from warpwater.bench import threads_bench
from warpwater.core import WarpwaterError


def test_quick_rows(monkeypatch):
    monkeypatch.setattr(cpu_threads, "MIN_BAND_ELEMENTS", 64)  # the tiny launches split too
    before = cpu_threads.cpu_threads()
    rows = threads_bench.run("cpu", repeats=1, quick=True, threads=2, rounds=1)
    assert cpu_threads.cpu_threads() == before
    assert [r["case"] for r in rows] == ["raytrace", "render_ocean", "volume_traced", "bodies"]
    for r in rows:
        assert r["area"] == "threads" and r["threads"] == 2 and r["ms"] > 0 and r["baseline_ms"] > 0
        assert r["scaling"] == pytest.approx(r["baseline_ms"] / r["ms"]) and r["best_scaling"] > 0
        assert r["cpu_ms_1"] > 0 and r["cpu_ms_n"] > 0 and r["parallelism"] > 0
        assert r["error"] == 0.0, r
    short = threads_bench.scaling_rows(threads=2, repeats=1, rounds=1, quick=True, names={"bodies"})
    assert len(short) == 1 and short[0][0] == "bodies" and short[0][3] > 0
    assert threads_bench.run("cpu", quick=True, threads=2, names=set()) == []
    with pytest.raises(WarpwaterError, match="threads"):
        threads_bench.run("cpu", quick=True, threads=1)
