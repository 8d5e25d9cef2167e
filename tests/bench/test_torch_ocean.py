"""The torch baseline's step (warpwater/bench/torch_ocean.py) is the ocean's step: its channel
coefficients and map gather, applied in float64 numpy, give SpectralOcean's maps; with torch
installed the TorchOceanStep itself is checked on the CPU (and its CUDA-graph replay on a GPU)."""

import numpy as np
import pytest

from warpwater.bench import torch_ocean
from warpwater.waves import SpectralOcean, Spectrum

T = 2.0


def _ocean():
    return SpectralOcean(Spectrum("jonswap", wind_speed=12.0, fetch=2e5), resolution=64, patch_sizes=(300.0, 40.0),
                         choppiness=0.8, device="cpu")


def _numpy_step(h0, omega, patch_sizes, lam, t):
    """The torch step's arithmetic in float64 numpy: (12, C, N, N) map planes."""
    n = h0.shape[-1]
    minus = (-np.arange(n)) % n
    b = np.conj(h0[:, minus][:, :, minus])
    e = np.exp(-1j * omega * t)
    h = h0 * e + b * np.conj(e)
    ht = 1j * omega * (b * np.conj(e) - h0 * e)
    a = torch_ocean.channel_coefficients(n, patch_sizes, lam)
    spec = np.concatenate([a[:, :4] * h[:, None], a[:, 4:] * ht[:, None]], axis=1)
    fields = np.fft.ifft2(spec) * n * n
    parts = np.stack([fields.real, fields.imag], axis=-1)
    return parts[:, list(torch_ocean.MAP_CHANNEL), :, :, list(torch_ocean.MAP_PART)]


def _ocean_planes(ocean):
    p = ocean.params(ocean.device)
    maps = [p.displacement.numpy(), p.ddx.numpy(), p.ddz.numpy(), p.velocity.numpy()]
    return np.concatenate([np.moveaxis(m, -1, 0) for m in maps], axis=0).astype(np.float64)


def test_coefficients_and_gather_give_the_ocean_maps():
    """float32 FFT and float32 h0 on the ocean's side: 2e-5 of each plane's max |value| (measured
    ~1e-6); a wrong coefficient or gather index is off by O(1)."""
    ocean = _ocean()
    ocean.update(T)
    h0 = ocean.h0.numpy().astype(np.float64)
    want = _numpy_step(h0[..., 0] + 1j * h0[..., 1], ocean.omega.numpy(), ocean.patch_sizes, ocean.choppiness, T)
    got = _ocean_planes(ocean)
    assert got.shape == want.shape == (12, 2, 64, 64)
    for i in range(12):
        scale = np.abs(got[i]).max()
        assert scale > 0, i
        assert np.abs(got[i] - want[i]).max() <= 2e-5 * scale, (i, np.abs(got[i] - want[i]).max(), scale)


def _torch():
    """torch, or a skip: an optional baseline, not in the test extra (the GPU machine has it)."""
    try:
        import torch
    except ImportError:
        pytest.skip("optional baseline: torch is not installed (the GPU ocean bench's baseline)")
    return torch


def _torch_step(torch, ocean, device):
    h0 = ocean.h0.numpy()
    keep = float(np.exp(-(1.0 / 60.0) / ocean.foam_decay))
    step = torch_ocean.TorchOceanStep(torch, h0[..., 0] + 1j * h0[..., 1], ocean.omega.numpy(), ocean.patch_sizes,
                                      ocean.choppiness, ocean.foam_threshold, ocean.foam_gain, keep, device=device)
    step.t.fill_(T - step.dt)  # the step advances t first
    return step


def test_torch_step_matches_the_ocean_cpu():
    """float32 phase omega t (t = 2 s) and float32 FFTs: 1e-4 of each plane's max |value|; foam
    from the first step is clamp((threshold - J) gain, 0, 1) of the step's own Jacobian."""
    torch = _torch()
    ocean = _ocean()
    ocean.update(T)
    step = _torch_step(torch, ocean, "cpu")
    step.step()
    got = step.maps.numpy().astype(np.float64)
    want = _ocean_planes(ocean)
    for i in range(12):
        scale = np.abs(want[i]).max()
        assert np.abs(got[i] - want[i]).max() <= 1e-4 * scale, i
    jac = (1 + got[3]) * (1 + got[8]) - got[5] ** 2
    np.testing.assert_allclose(step.foam.numpy(), np.clip((ocean.foam_threshold - jac) * ocean.foam_gain, 0, 1),
                               atol=1e-5)


def test_torch_graph_replay_equals_eager():
    """On a GPU: a CUDA-graph replay of the step from the same state gives the eager step's maps."""
    torch = _torch()
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    ocean = _ocean()
    step = _torch_step(torch, ocean, "cuda:0")
    graph = torch_ocean.capture_graph(torch, step.step)
    step.t.fill_(T - step.dt)
    step.foam.zero_()
    graph.replay()
    replayed = step.maps.clone()
    step.t.fill_(T - step.dt)
    step.foam.zero_()
    step.step()
    assert torch.equal(replayed, step.maps)
