"""`warpwater bench ocean`: one spectral-ocean step (evolve + 6 inverse FFTs per cascade + maps +
foam) for 1 and 4 cascades at several N, beside the same step written with numpy.fft (CPU) or
torch.fft / cuFFT (CUDA, :mod:`.torch_ocean`), measured in the same run. The ocean reduces omega t
mod 2 pi per mode in float64 (exact at any t); the baselines use a plain float32 phase, as a naive
step would.

Rows per (N, cascades):

- ``fft_ocean_<C>_cascade``: wall time with the device synchronised (CPU: against numpy; CUDA:
  against the torch step launched eagerly, so both pay Python launch overhead);
- CUDA only, ``..._graph``: the ocean step replayed from a CUDA graph (``wp.ScopedCapture``)
  against the torch step replayed from a ``torch.cuda.CUDAGraph`` (static tensors, every channel
  in one ``torch.fft.ifft2``), both timed with CUDA events; goal for 4 x 512^2: <= 1.0x the
  torch step and <= 0.15 ms;
- CUDA only, ``cufft_floor_<C>_cascade``: that one batched cuFFT call of every channel alone (graph,
  CUDA events), the floor of any step built on cuFFT; its baseline is the ocean's graph step;
- ``..._displacement``: the ocean with only displacement required (``WaveModel.require``; rows
  skipped with a note on a tree without it) against the full step, timed the same way (graph on
  CUDA); goal (CUDA): <= 0.5x the full step; ``equals_full``: its displacement map is the full
  step's, bit for bit.

A piece that fails (no torch, a capture error) leaves its row with ``ms`` NaN and ``failure``
saying why; the others still run. ``goal`` / ``pass`` are set on the rows the issue gives goals for.

Error: the ocean's height map at 64 random texels of cascade 0 against the float64 direct sum over
every mode (:func:`warpwater.bench.reference.ocean_direct_sum`), relative to the map's max |h|;
``baseline_error``: the torch step's height map against the ocean's at the same t (CUDA).
"""

import numpy as np
import warp as wp

from ..core import resolve_device
from ..waves.ocean import SpectralOcean
from ..waves.spectrum import Spectrum
from . import reference as ref
from .timing import goal_lines, time_host_ms, time_ms

PATCHES = (1000.0, 230.0, 53.0, 12.0)


def _baseline_step_numpy(h0, omega, patch, t, lam):
    """The same step as SpectralOcean.update in numpy complex64 (evolve, 11 real fields, ifft2)."""
    c, n, _ = h0.shape
    idx = np.fft.fftfreq(n, 1.0 / n).astype(np.float32)
    minus = (-np.arange(n)) % n
    out = []
    for ci in range(c):
        kx = (2 * np.pi * idx / patch[ci])[:, None] * np.ones((1, n), np.float32)
        kz = kx.T.copy()
        k = np.hypot(kx, kz)
        inv_k = np.divide(1.0, k, out=np.zeros_like(k), where=k > 0)
        a = h0[ci]
        b = np.conj(a[minus][:, minus])
        e = np.exp(-1j * omega[ci] * t).astype(np.complex64)
        h = a * e + b * np.conj(e)
        ht = 1j * omega[ci] * (b * np.conj(e) - a * e)
        spec = np.stack([h + 1j * (1j * kx * h), 1j * kz * h + 1j * (1j * kx * inv_k * h),
                         1j * kz * inv_k * h + 1j * (-kx * kx * inv_k * h),
                         -kz * kz * inv_k * h + 1j * (-kx * kz * inv_k * h),
                         ht + 1j * (1j * kx * inv_k * ht), 1j * kz * inv_k * ht]).astype(np.complex64)
        f = np.fft.ifft2(spec) * (n * n)
        out.append((f[0].real, lam * f[1].imag, lam * f[2].real))
    return out


def _failure(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0][:300] if text else ''}"


def _graph_ms(ocean, device, repeats: int, t: float) -> float:
    """The ocean's update to time ``t`` captured in a CUDA graph, timed replaying it (CUDA events)."""
    from .fft_bench import time_warp_ms

    if not device.is_cuda:
        raise ValueError(f"a CUDA graph needs a CUDA device, got {device}")
    ocean.update(t - 1.0 / 60.0)  # launches recorded and modules loaded before the capture
    with wp.ScopedCapture(device) as capture:
        ocean.update(t)
    graph = capture.graph
    return time_warp_ms(lambda: wp.capture_launch(graph), device, repeats)


def _stepper(ocean, device):
    t = [1.0]

    def step():
        t[0] += 1.0 / 60.0
        ocean.update(t[0])

    return step


def _row(case, n, c, device, ms, baseline, base_ms, err, **extra) -> dict:
    return {"area": "ocean", "case": case, "quality": n, "quality_name": "N", "size": c * n * n,
            "device": str(device), "ms": ms, "baseline": baseline, "baseline_ms": base_ms,
            "speedup": base_ms / ms if ms > 0 else float("nan"), "error": err,
            "error_metric": "max |h - h_direct_sum| / max |h| (cascade 0)", **extra}


def _torch_rows(torch, ocean, h0c, om, n, c, device, repeats, err, ww_wall_ms) -> list[dict]:
    """The CUDA rows against torch: eager (launch overhead), graph against graph, the cuFFT floor."""
    from .torch_ocean import TorchOceanStep, capture_graph, events_ms

    rows = []
    tdev = torch.device(f"cuda:{device.ordinal}")
    keep = float(np.exp(-(1.0 / 60.0) / ocean.foam_decay))
    base = None
    try:
        base = TorchOceanStep(torch, h0c, om, ocean.patch_sizes, ocean.choppiness, ocean.foam_threshold,
                              ocean.foam_gain, keep, device=tdev)
        base_ms = time_ms(base.step, device, repeats)
        torch.cuda.synchronize(tdev)
        rows.append(_row(f"fft_ocean_{c}_cascade", n, c, device, ww_wall_ms,
                         "torch.fft (cuFFT) same step, eager: Python launch overhead on both sides", base_ms, err))
    except Exception as exc:
        rows.append(_row(f"fft_ocean_{c}_cascade", n, c, device, ww_wall_ms, "torch.fft (cuFFT) same step, eager",
                         float("nan"), err, failure=_failure(exc)))
    goal = c == 4 and n == 512
    extra = {"goal": "<= 1.0x torch graph step and <= 0.15 ms"} if goal else {}
    ww_graph = float("nan")
    try:
        ww_graph = _graph_ms(ocean, device, repeats, 3.0)
    except Exception as exc:
        extra["failure"] = f"warpwater capture: {_failure(exc)}"
    torch_graph = float("nan")
    if base is not None:
        try:
            graph = capture_graph(torch, base.step)
            torch_graph = events_ms(torch, graph.replay, repeats)
            base.t.fill_(2.0 - base.dt)  # the torch step's height at t = 2 (it advances t first)
            base.step()
            ocean.update(2.0)
            h_t = base.height()[0].cpu().numpy().astype(np.float64)
            h_w = ocean.params(device).displacement.numpy()[0, :, :, 1].astype(np.float64)
            extra["baseline_error"] = float(np.abs(h_t - h_w).max() / max(np.abs(h_w).max(), 1e-12))
        except Exception as exc:
            extra["failure"] = (extra.get("failure", "") + f" torch capture: {_failure(exc)}").strip()
    extra["ratio_to_torch_graph"] = ww_graph / torch_graph if torch_graph > 0 else float("nan")
    if goal:
        extra["pass"] = bool(ww_graph <= torch_graph and ww_graph <= 0.15) if np.isfinite(ww_graph + torch_graph) \
            else None
    rows.append(_row(f"fft_ocean_{c}_cascade_graph", n, c, device, ww_graph,
                     "torch.fft (cuFFT) same step, torch.cuda.CUDAGraph, one batched ifft2 (CUDA events)",
                     torch_graph, err, **extra))
    if base is not None:
        try:
            floor_graph = capture_graph(torch, base.transform)
            floor_ms = events_ms(torch, floor_graph.replay, repeats)
            rows.append(_row(f"cufft_floor_{c}_cascade", n, c, device, floor_ms,
                             f"warpwater step, CUDA graph (row: one torch.fft.ifft2 of all {6 * c} channels; "
                             f"speedup = step / floor)", ww_graph, float("nan"),
                             error_metric="none (the bare batched cuFFT, CUDA graph)"))
        except Exception as exc:
            rows.append(_row(f"cufft_floor_{c}_cascade", n, c, device, float("nan"), "warpwater step (graph)",
                             ww_graph, float("nan"), failure=_failure(exc)))
    return rows


def _displacement_row(spec, ocean, n, c, device, repeats, full_ms, sel, want) -> dict | None:
    """The displacement-only step against the full one (graph on CUDA), or None where the tree has
    no ``WaveModel.require``. Its error is its own height's; ``equals_full``: its displacement map
    at t = 2 is the full ``ocean``'s, bit for bit."""
    probe = SpectralOcean(spec, resolution=n, patch_sizes=PATCHES[:c], choppiness=1.0, device=device)
    if not hasattr(probe, "require"):
        return None
    extra = {"goal": "<= 0.5x the full step"} if device.is_cuda else {}  # the issue's goal is the H100's
    err = float("nan")
    try:
        probe.require(["displacement"])
        ms = _graph_ms(probe, device, repeats, 3.0) if device.is_cuda else time_ms(_stepper(probe, device),
                                                                                 device, repeats)
        probe.update(2.0)
        ocean.update(2.0)
        got = probe.params(device).displacement.numpy()
        err = float(np.abs(got[0, sel[:, 0], sel[:, 1], 1] - want).max() / max(np.abs(want).max(), 1e-12))
        extra["equals_full"] = bool(np.array_equal(got, ocean.params(device).displacement.numpy()))
    except Exception as exc:
        ms, extra["failure"] = float("nan"), _failure(exc)
    ratio = ms / full_ms if full_ms > 0 else float("nan")
    extra["ratio_to_full"] = ratio
    if device.is_cuda:
        extra["pass"] = bool(ratio <= 0.5) if np.isfinite(ratio) else None
    how = "CUDA graph" if device.is_cuda else "wall"
    return _row(f"fft_ocean_{c}_cascade_displacement", n, c, device, ms, f"warpwater full step ({how})", full_ms,
                err, **extra)


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    sizes = (64,) if quick else (128, 256, 512)
    cascades = (1, 2) if quick else (1, 4)
    spec = Spectrum("jonswap", wind_speed=12.0, fetch=2e5, spreading="hasselmann")
    rows = []
    torch, torch_note = None, None
    if device.is_cuda:
        try:
            import torch  # noqa: F811
        except Exception as exc:  # ImportError, or a broken CUDA install's OSError
            torch_note = f"torch is not importable ({_failure(exc)}): the CUDA rows against torch are skipped"
    skipped_displacement = False
    for n in sizes:
        for c in cascades:
            ocean = SpectralOcean(spec, resolution=n, patch_sizes=PATCHES[:c], choppiness=1.0, device=device)
            ms = time_ms(_stepper(ocean, device), device, repeats)
            h0 = ocean.h0.numpy()
            h0c = (h0[..., 0] + 1j * h0[..., 1]).astype(np.complex64)
            om = ocean.omega.numpy()  # float64; the baselines keep numpy/torch's float32 phase omega t
            om32 = om.astype(np.float32)
            ocean.update(2.0)
            rng = np.random.default_rng(n + c)
            sel = rng.integers(0, n, (64, 2))
            got = ocean.params(device).displacement.numpy()[0, sel[:, 0], sel[:, 1], 1]
            want = ref.ocean_direct_sum(h0c[0].astype(np.complex128), om[0].astype(np.float64),
                                        ocean.patch_sizes[0], sel * ocean.patch_sizes[0] / n, 2.0)["height"]
            err = float(np.abs(got - want).max() / max(np.abs(want).max(), 1e-12))
            extra = {"bytes_per_cascade": ocean.memory_bytes()}
            if device.is_cuda and torch is not None:
                cuda_rows = _torch_rows(torch, ocean, h0c, om32, n, c, device, repeats, err, ms)
                for r in cuda_rows:
                    r.update(extra)
                rows.extend(cuda_rows)
                full_ms = next(r["ms"] for r in cuda_rows if r["case"].endswith("_graph"))
            else:
                if device.is_cuda:
                    rows.append(_row(f"fft_ocean_{c}_cascade", n, c, device, ms, "torch.fft (cuFFT), same step",
                                     float("nan"), err, failure=torch_note, **extra))
                else:
                    base_ms = time_host_ms(lambda: _baseline_step_numpy(h0c, om32, ocean.patch_sizes, 1.5, 1.0),
                                           max(1, repeats // 3))
                    rows.append(_row(f"fft_ocean_{c}_cascade", n, c, device, ms, "numpy.fft complex64, same step",
                                     base_ms, err, **extra))
                full_ms = _graph_ms(ocean, device, repeats, 3.0) if device.is_cuda else ms
            disp = _displacement_row(spec, ocean, n, c, device, repeats, full_ms, sel, want)
            if disp is None:
                skipped_displacement = True
            else:
                disp.update(extra)
                rows.append(disp)
    if skipped_displacement:
        print("ocean: displacement-only rows skipped (this tree has no WaveModel.require)")
    if torch_note:
        print(f"ocean: {torch_note}")
    return rows


def format_goals(rows) -> str:
    """The rows with a goal (pass / fail) and every failure, one line each ('' when none)."""
    return goal_lines(rows, lambda r: f"{r['ms']:.4f} ms vs {r['baseline_ms']:.4f} ms ({r['goal']})")
