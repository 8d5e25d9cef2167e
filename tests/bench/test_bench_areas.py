"""Each benchmark area's quick run on the CPU: the row schema, and every row's error against its
area's reference meets that area's stated bound (times are not asserted). Render is tested in
tests/render (its bench is being changed by issue 6)."""

import math

import pytest

from warpwater.bench import bodies_bench, ocean_bench, runner, waves_bench

REQUIRED = {"area", "case", "quality", "size", "device", "ms", "baseline", "baseline_ms", "speedup", "error",
            "error_metric"}


def check_schema(rows, area):
    assert rows
    for r in rows:
        assert REQUIRED <= set(r), (REQUIRED - set(r), r)
        assert r["area"] == area and r["device"] == "cpu"
        assert r["ms"] > 0 and r["baseline_ms"] > 0 and math.isfinite(r["error"]) and r["error"] >= 0
        assert r["speedup"] == pytest.approx(r["baseline_ms"] / r["ms"])
    runner.format_table(rows)  # the printed table accepts every row


def test_waves_area():
    """float32 kernels vs float64 numpy over |x| <= 200 m with <= 16 waves: the phase k x is
    good to ~eps32 * k |x| ~ 1e-5 rad, the domain-warp chain amplifies it a few times: bound
    5e-5 of sum A (measured <= 5e-6)."""
    rows = waves_bench.run(device="cpu", repeats=1, quick=True)
    check_schema(rows, "waves")
    assert {r["case"] for r in rows} == {"sines", "sines_sharp_warp", "gerstner"}
    for r in rows:
        assert r["error"] < 5e-5, r


def test_ocean_area():
    """The Warp FFT ocean's height map vs the float64 direct sum over every mode: float32 FFT
    round-off ~ eps32 log2 N: bound 1e-5 of max |h| (measured ~1.5e-7)."""
    rows = ocean_bench.run(device="cpu", repeats=1, quick=True)
    check_schema(rows, "ocean")
    full = [r for r in rows if not r["case"].endswith("_displacement")]
    assert {r["case"] for r in full} == {"fft_ocean_1_cascade", "fft_ocean_2_cascade"}
    for r in rows:
        assert r["error"] < 1e-5, r
        assert r["bytes_per_cascade"] > 0
    disp = [r for r in rows if r["case"].endswith("_displacement")]
    if hasattr(ocean_bench.SpectralOcean, "require"):  # the displacement-only step beside the full one
        assert {r["case"] for r in disp} == {"fft_ocean_1_cascade_displacement", "fft_ocean_2_cascade_displacement"}
        for r in disp:
            assert r["ratio_to_full"] == pytest.approx(r["ms"] / r["baseline_ms"]) and "goal" not in r  # H100 goal
            assert r["equals_full"] is True  # the reduced step's displacement is the full step's, bit for bit
    else:
        assert not disp


def test_bodies_area():
    """Wrench vs the float64 reference within 1e-5 of rho g V (float32 positions, atomics over
    <= 8 samples); settled drafts within 1e-3 of rho_b / rho_w h; the FFT-ocean rows report a
    finite state (error 0)."""
    rows = bodies_bench.run(device="cpu", repeats=1, quick=True)
    check_schema([r for r in rows if r["case"] != "newton_adapter"], "bodies")
    for r in rows:
        if r["case"] in ("sines", "gerstner"):
            assert r["error"] < 1e-5, r
        elif r["case"] == "box_draft_flat":
            assert r["error"] < 1e-3, r
        elif r["case"] == "spectral_4_cascade":
            assert r["error"] == 0.0, r


def test_run_bench_writes_json(tmp_path):
    import json

    out = tmp_path / "rows.json"
    rows = runner.run_bench("ocean", device="cpu", json_path=out, repeats=1, quick=True, echo=False)
    data = json.loads(out.read_text())
    assert len(data) == len(rows) + 1 and "meta" in data[-1]


def test_worlds_area():
    """Batched worlds vs one-at-a-time steps on the CPU (quick: W = 1, 8): the schema, both
    baselines measured, and one batched step equals the worlds stepped alone bit for bit on the
    CPU (error 0, tests/bodies/test_worlds.py says why)."""
    from warpwater.bench import worlds_bench

    rows = worlds_bench.run(device="cpu", repeats=1, quick=True)
    check_schema(rows, "worlds")
    assert [r["size"] for r in rows] == [1, 8]
    for r in rows:
        assert r["case"] == "batched_step" and r["baseline_measured"] and r["timing"] == "eager"
        assert r["error"] == 0.0, r
        assert r["world_steps_per_s"] == pytest.approx(r["size"] * r["steps_per_s"])
