"""`warpwater bench dynamic` on the CPU (quick sizes): the rows, their errors against the float64
numpy run of the same solver, and the numpy baseline computing the layer's own outputs.

Bounds: one float32 step loses ~5e-7 of the field in relative L2 (an absorb multiply, a forward
and an inverse FFT at ~1.5e-7 each, tests/waves/test_fft.py, 2 x 2 float32 coefficients at
~6e-8); the step is a contraction, so after K steps the error is at most K x 5e-7 (K = 20:
1e-5; measured 1.6e-6 to 2.5e-6). The slope maps weight each mode's round-off by k, which is
flat in k while the field's content sits at k ~ 1 / a (sources of radius a = 2 dx): at most
~4x the height's, 4 K x 5e-7 = 4e-5 (measured <= 1e-5). Two float32 runs (baseline, layer)
differ by at most the sum of their errors. An indexing, sign or coefficient error is O(1)."""

import math

import numpy as np
import pytest

from warpwater.bench import dynamic_bench as db
from warpwater.bench import runner

REQUIRED = {"area", "case", "quality", "size", "device", "ms", "baseline", "baseline_ms", "speedup", "error",
            "error_metric"}
PER_STEP = 5e-7
K = db.ERROR_STEPS


@pytest.fixture(scope="module")
def rows():
    return db.run(device="cpu", repeats=1, quick=True)


def test_rows_exist_with_finite_times_and_errors_within_the_bound(rows):
    steps = [r for r in rows if r["case"].startswith("step_")]
    assert {(r["quality"], r["sources"]) for r in steps} == {(n, s) for n in (64, 128) for s in db.SOURCE_COUNTS}
    for r in rows:
        assert REQUIRED <= set(r), (REQUIRED - set(r), r)
        assert r["area"] == "dynamic" and r["device"] == "cpu" and "failure" not in r, r
        assert math.isfinite(r["ms"]) and r["ms"] > 0 and math.isfinite(r["baseline_ms"]) and r["baseline_ms"] > 0
        if r["case"].startswith("step_"):
            assert 0 < r["sources_ms"] < r["ms"] * 2, r  # the sources alone: part of the step (noisy timer)
        assert r["speedup"] == pytest.approx(r["baseline_ms"] / r["ms"])
        assert "goal" not in r  # the goals are for 512^2 and 1024^2 (full run)
    for r in steps:
        print(r["quality"], r["sources"], r["ms"], r["baseline_ms"], r["error"], r["maps_error"], r["baseline_error"])
        assert 0 < r["error"] < K * PER_STEP, r
        assert 0 < r["maps_error"] < 4 * K * PER_STEP, r
        assert 0 < r["baseline_error"] < 8 * K * PER_STEP, r
    frame = next(r for r in rows if r["case"] == "frame_layered")
    assert frame["added_ms"] == pytest.approx(frame["ms"] - frame["baseline_ms"])
    assert frame["error"] < 1e-5, frame  # the layer's h reaches the frame's mesh (float32 sums)
    print(runner.format_table(rows))
    assert db.format_goals(rows) == ""


@pytest.mark.parametrize("count", [1, 256])
def test_numpy_baseline_reproduces_the_layers_maps(count):
    """One step of sources appearing on still water: the complex64 numpy baseline's four maps
    (h, dh/dx, dh/dz, dh/dt) against the layer's, relative L2 each < 1e-5 (one step's float32
    round-off on both sides, ~2 x 5e-7 for h, k-weighted for the slopes; measured <= 2.2e-6)."""
    layer = db.make_layer(64, "cpu")
    acc = db.accuracy(64, count, "cpu", steps=1, baseline=db.NumpyDynamicStep(layer, np.complex64))
    maps = acc["layer_maps"]
    assert all(np.abs(maps[..., c]).max() > 0 for c in range(4))
    assert acc["baseline_error"] < 1e-5, acc["baseline_error"]
    assert acc["error"] < 2 * PER_STEP and acc["maps_error"] < 1e-5


def test_float64_reference_is_the_layers_solver():
    """The float64 run with the layer's step changed (no absorbing band) is off by far more than
    round-off: the comparison can fail."""
    layer = db.make_layer(64, "cpu")
    wrong = db.NumpyDynamicStep(layer, np.complex128)
    wrong.keep2[:] = 1.0
    acc = db.accuracy(64, 16, "cpu", steps=K, baseline=wrong)
    assert acc["baseline_error"] > 1e-3, acc["baseline_error"]


def test_torch_step_is_the_numpy_step():
    """With torch installed: the torch baseline's step (CPU tensors here, the same code the CUDA
    rows time and graph-capture) gives the complex64 numpy step's maps after K steps of the same
    sources A -> B (two float32 runs: 8 K x 5e-7)."""
    torch = pytest.importorskip("torch", reason="optional baseline: torch is not installed (the GPU bench baseline)")
    layer = db.make_layer(64, "cpu")
    a = db.source_positions(64, 16)
    b = a + np.array(db.VELOCITY) * db.DT
    radius = db.RADIUS_CELLS * layer.cell
    ref = db.NumpyDynamicStep(layer, np.complex64)
    step = db.TorchDynamicStep(torch, db.NumpyDynamicStep(layer, np.complex64), b, a, db.VOLUME, radius, "cpu")
    for _ in range(K):
        ref.move_sources(b, db.VOLUME, radius, a)
        ref.step()
        step.step()
    assert db._maps_rel(step.maps.double().numpy(), ref.maps.astype(np.float64)) < 8 * K * PER_STEP


def test_torch_pieces_of_the_cuda_rows_on_the_cpu():
    """With torch installed: the CUDA rows' torch pieces run on CPU tensors: the check against
    the layer (20 steps of the same move A -> B, two float32 runs plus the move's cancellation,
    new - old spread: 8 K x 5e-7) and the timing, whose graph capture fails off CUDA and is
    reported as a note with the eager time kept, not raised."""
    torch = pytest.importorskip("torch", reason="optional baseline: torch is not installed (the GPU bench baseline)")
    import warp as wp

    cpu = wp.get_device("cpu")
    assert db._torch_check(torch, 64, 16, cpu) < 8 * K * PER_STEP
    layer = db.make_layer(64, cpu)
    a = db.source_positions(64, 16)
    graph_ms, eager_ms, note = db._torch_ms(torch, layer, a, a + 0.01, db.RADIUS_CELLS * layer.cell, 1, cpu)
    assert math.isnan(graph_ms) and eager_ms > 0 and note.startswith("torch capture:"), (graph_ms, eager_ms, note)


def test_a_failing_piece_is_a_nan_row_with_its_failure(monkeypatch):
    """A piece that raises leaves NaN and ``failure`` in its rows; the other rows still run."""
    def broken(self):
        raise RuntimeError("baseline broke")

    monkeypatch.setattr(db, "SOURCE_COUNTS", (1,))
    monkeypatch.setattr(db.NumpyDynamicStep, "step", broken)
    rows = db.run(device="cpu", repeats=1, quick=True)
    steps = [r for r in rows if r["case"].startswith("step_")]
    assert len(steps) == 2 and all(math.isnan(r["ms"]) and "baseline broke" in r["failure"] for r in steps)
    frame = next(r for r in rows if r["case"] == "frame_layered")
    assert "failure" not in frame and frame["ms"] > 0
    assert "failure step_1_sources N=64: RuntimeError: baseline broke" in db.format_goals(rows)
    runner.format_table(rows)
