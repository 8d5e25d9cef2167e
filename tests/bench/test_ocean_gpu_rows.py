"""The CUDA rows of `warpwater bench ocean` record failures instead of raising, and the goal lines
print; the CUDA-graph torch rows themselves run only on a GPU with torch (skipped otherwise)."""

import math

import pytest

from warpwater.bench import ocean_bench


class _NoTorch:
    """Stands in for a torch whose every call fails (a broken install)."""

    def __getattr__(self, name):
        if name == "device":
            return lambda spec: spec
        raise RuntimeError(f"torch.{name} is broken here")


def test_torch_rows_record_failures():
    ocean = ocean_bench.SpectralOcean(resolution=64, patch_sizes=(100.0,), device="cpu")
    h0 = ocean.h0.numpy()
    rows = ocean_bench._torch_rows(_NoTorch(), ocean, h0[..., 0] + 1j * h0[..., 1], ocean.omega.numpy(), 64, 1,
                                   ocean.device, 1, 0.0, 1.0)
    assert [r["case"] for r in rows] == ["fft_ocean_1_cascade", "fft_ocean_1_cascade_graph"]
    assert "torch.from_numpy is broken" in rows[0]["failure"] and math.isnan(rows[0]["baseline_ms"])
    assert rows[0]["ms"] == 1.0  # the ocean's own wall time is kept
    assert "warpwater capture" in rows[1]["failure"] and math.isnan(rows[1]["ms"])
    text = ocean_bench.format_goals(rows)
    assert text.count("failure ") == 2


def test_format_goals():
    rows = [{"case": "fft_ocean_4_cascade_graph", "quality": 512, "ms": 0.1, "baseline_ms": 0.2,
             "goal": "<= 1.0x torch graph step and <= 0.15 ms", "pass": True},
            {"case": "fft_ocean_4_cascade_displacement", "quality": 512, "ms": 0.08, "baseline_ms": 0.1,
             "goal": "<= 0.5x the full step", "pass": False},
            {"case": "fft_ocean_1_cascade", "quality": 128, "ms": 0.1, "baseline_ms": 0.2}]
    lines = ocean_bench.format_goals(rows).splitlines()
    assert len(lines) == 2 and lines[0].endswith("pass") and lines[1].endswith("FAIL")
    assert ocean_bench.format_goals(rows[2:]) == ""


def test_cuda_rows_on_gpu():
    """On a GPU with torch: graph rows for both sides, the cuFFT floor, and the torch step's height
    equal to the ocean's (float32 phase and FFT round-off: 1e-4 of max |h|)."""
    torch = pytest.importorskip("torch", reason="optional baseline: torch is not installed (the GPU bench baseline)")
    import warp as wp

    if not torch.cuda.is_available() or not wp.is_cuda_available():
        pytest.skip("needs CUDA")
    rows = ocean_bench.run(device="cuda:0", repeats=3, quick=True)
    by_case = {(r["case"], r["quality"]): r for r in rows}
    for c in (1, 2):
        graph = by_case[(f"fft_ocean_{c}_cascade_graph", 64)]
        assert "failure" not in graph, graph
        assert graph["ms"] > 0 and graph["baseline_ms"] > 0 and graph["baseline_error"] < 1e-4
        floor = by_case[(f"cufft_floor_{c}_cascade", 64)]
        assert "failure" not in floor and floor["ms"] > 0
