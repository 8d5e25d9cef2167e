"""`warpwater bench dynamic`: one step of the dynamic wave layer (issue 17) with S moving volume
sources, beside the same solver written with numpy (CPU) or torch (CUDA) in the same run.

**What one timed step is** (warpwater and the baselines alike):

1. sources: ``DynamicWaves.move_volume_sources`` of S sources moving from positions A to B
   (device arrays, no host checks; each source's two truncated-Gaussian spreads, normalised on the
   grid, differenced and added to h) — the per-step injection a floating body uses
   (``warpwater.bodies.wave_sources``). Every timed step re-applies the same move A -> B;
2. the layer step: absorb (h, phi *= exp(-sigma dt) in the band), forward FFT of h + i phi, the
   exact 2 x 2 map per mode (w^2 = g k tanh(k d), damping e^(-(gamma + 2 nu k^2) dt)), inverse FFT;
3. the sampler's four maps (h, dh/dx, dh/dz, dh/dt; ``update`` at the state time: two packed
   spectra, one batched 2-channel inverse FFT, the unpack with the band's -sigma h).

So a row's ``ms`` is what a frame with one layer step costs the layer (sources + step + maps).

Timing: CPU, wall time with the device synchronised (median); the numpy baseline (complex64,
numpy.fft, the sources as one batched (S, W, W) spread and ``np.add.at``) likewise. CUDA: the
warpwater step recorded in a CUDA graph (``wp.ScopedCapture``) and replayed, CUDA events,
against the torch step (static tensors, ``torch.fft``, ``index_add_`` for the sources) recorded
in a ``torch.cuda.CUDAGraph``, CUDA events; ``ms_eager`` / ``baseline_ms_eager`` are the
launches from Python (wall, synchronised); ``sources_ms``: the sources alone, timed like ``ms``.
Where a capture fails the row falls back to the eager time and says so in ``timing`` and
``failure``. No torch on CUDA: baseline NaN with a note.

Error: the layer's h after K = ``ERROR_STEPS`` steps of sources moving in a straight line, against
the float64 numpy run of the same solver (:class:`NumpyDynamicStep`), relative L2
(``error``); ``maps_error``: the same for each of the four maps, the largest;
``baseline_error``: the timed baseline's four maps against the layer's (largest relative L2), the
check that the baseline computes the same outputs.

Goals (issue 17, on an H100): one 512^2 step <= 0.1 ms, 1024^2 <= 0.3 ms; ``goal`` is set on
those rows and ``pass`` on CUDA (None elsewhere). Row ``frame_layered``: the cost of adding the
layer to a rendered frame (:func:`frame_row`).
"""

import math

import numpy as np
import warp as wp

from ..core import resolve_device
from ..waves.dynamic import DynamicWaves
from .timing import goal_lines, time_host_ms, time_ms

CELL = 0.25
"""Grid spacing dx [m] of every benchmarked layer (an N-sample grid is N dx wide)."""
DT = 1.0 / 60.0
DEPTH = 4.0  # finite depth: the tanh branch is exercised
DAMPING = 0.02
VISCOSITY = 1e-6
RADIUS_CELLS = 2.0  # source radius a = 2 dx
VOLUME = 0.02  # m^3 per source
VELOCITY = (1.0, 0.3)  # m/s, the sources' motion
ERROR_STEPS = 20
SOURCE_COUNTS = (1, 16, 256)
GOALS_MS = {512: 0.1, 1024: 0.3}
CUTOFF = 3.0  # sources.SPREAD_CUTOFF
MAX_WINDOW = 64  # sources.MAX_WINDOW


def make_layer(n: int, device) -> DynamicWaves:
    return DynamicWaves(size=n * CELL, resolution=n, depth=DEPTH, dt=DT, damping=DAMPING, viscosity=VISCOSITY,
                        start_time=0.0, device=device)


def source_positions(n: int, count: int, seed: int = 0) -> np.ndarray:
    """(S, 2) float32-representable positions [m] inside the central 60 % of the grid (clear of the band)."""
    rng = np.random.default_rng(seed + 7 * count + n)
    return (rng.uniform(-0.3, 0.3, (count, 2)) * n * CELL).astype(np.float32).astype(np.float64)


class NumpyDynamicStep:
    """The layer's step (module docstring) in numpy, complex64 (timed) or complex128 (reference).

    Same packing (one complex field c = h + i phi, one fft2), same per-mode map with the decay
    folded into the coefficients and phi's k = 0 mode held at 0, same band, same sources and the
    same four maps from the stepped spectrum."""

    def __init__(self, layer: DynamicWaves, dtype=np.complex64):
        self.dtype = np.dtype(dtype)
        real = np.float32 if self.dtype == np.complex64 else np.float64
        self.real = real
        n, L = layer.resolution, layer.size
        self.n, self.cell = n, layer.cell
        self.origin = np.array(layer.origin, np.float64)
        k1 = 2.0 * np.pi * np.fft.fftfreq(n, 1.0 / n) / L
        kx, kz = np.meshgrid(k1, k1, indexing="ij")
        k = np.hypot(kx, kz)
        kk = k if layer.depth is None else k * np.tanh(k * layer.depth)
        w = np.sqrt(layer.gravity * kk)
        safe = np.where(w > 0, w, 1.0)
        cs, sn = np.cos(w * layer.dt), np.sin(w * layer.dt)
        rate = layer.damping + 2.0 * layer.viscosity * k**2
        d = np.exp(-rate * layer.dt)
        self.hh = (cs * d).astype(real)  # H' = H hh + Phi hp
        self.hp = (np.where(w > 0, kk / safe * sn, 0.0) * d).astype(real)
        self.ph = (np.where(w > 0, -layer.gravity / safe * sn, 0.0) * d).astype(real)  # Phi' = H ph + Phi pp
        pp = cs * d
        pp[0, 0] = 0.0  # gauge: phi's k = 0 mode held at 0
        self.pp = pp.astype(real)
        self.kk, self.rate = kk.astype(real), rate.astype(real)
        nyq = -(n // 2) * 2.0 * np.pi / L
        gx, gz = np.where(kx == nyq, 0.0, kx), np.where(kz == nyq, 0.0, kz)
        self.slope = (1j * gx - gz).astype(self.dtype)  # i gx H + i (i gz H)
        band = layer.border * n
        e = np.minimum(np.arange(n), n - 1 - np.arange(n)).astype(np.float64)
        prof = np.where(e < band, ((band - e) / max(band, 1e-300)) ** 2, 0.0) if band > 0 else np.zeros(n)
        sigma = layer.absorption * prof
        keep = np.exp(-sigma * layer.dt)
        self.keep2 = np.outer(keep, keep).astype(real)
        self.sigma2 = (sigma[:, None] + sigma[None, :]).astype(real)
        self.minus = (-np.arange(n)) % n
        self.c = np.zeros((n, n), self.dtype)
        self.maps = np.zeros((n, n, 4), real)

    def spread(self, xz, volume, radius):
        """(flat indices, dh) of the truncated, grid-normalised Gaussian spreads of S sources."""
        n, dx, o = self.n, self.cell, self.origin
        xz = np.asarray(xz, np.float64).reshape(-1, 2)
        volume = np.broadcast_to(np.asarray(volume, np.float64), (xz.shape[0],))
        half = min(int(math.ceil(CUTOFF * radius / dx)) + 1, MAX_WINDOW)
        off = np.arange(-half, half + 1)
        ci = np.round((xz - o) / dx).astype(np.int64)
        ii = ci[:, 0, None, None] + off[None, :, None]
        jj = ci[:, 1, None, None] + off[None, None, :]
        valid = (ii >= 0) & (ii < n) & (jj >= 0) & (jj < n)
        q = ((o[0] + ii * dx - xz[:, 0, None, None]) ** 2 + (o[1] + jj * dx - xz[:, 1, None, None]) ** 2) / radius**2
        w = np.where(valid & (q < CUTOFF * CUTOFF), np.exp(-q), 0.0)
        total = w.sum(axis=(1, 2))
        scale = np.where(total > 0, volume / np.where(total > 0, total, 1.0) / (dx * dx), 0.0)
        flat = np.clip(ii, 0, n - 1) * n + np.clip(jj, 0, n - 1)
        return np.broadcast_to(flat, w.shape).reshape(-1), (w * scale[:, None, None]).astype(self.real).reshape(-1)

    def move_sources(self, new_xz, volume, radius, old_xz=None):
        """h += spread(new) - spread(old) (old None: the sources appear)."""
        h = self.c.view(self.real).reshape(-1)[0::2]  # the real parts, a view
        idx, val = self.spread(new_xz, volume, radius)
        np.add.at(h, idx, val)
        if old_xz is not None:
            idx, val = self.spread(old_xz, volume, radius)
            np.add.at(h, idx, -val)

    def step(self):
        """Absorb, propagate one dt, and write the four maps from the stepped spectrum."""
        self.c *= self.keep2
        spec = np.fft.fft2(self.c)
        conj_minus = np.conj(spec[self.minus][:, self.minus])
        hs = (spec + conj_minus) * 0.5
        ps = (spec - conj_minus) * -0.5j
        h2 = hs * self.hh + ps * self.hp
        p2 = hs * self.ph + ps * self.pp
        self.c = np.fft.ifft2(h2 + 1j * p2).astype(self.dtype, copy=False)
        ht = p2 * self.kk - h2 * self.rate
        f = np.fft.ifft2(np.stack([h2 + 1j * ht, h2 * self.slope]), axes=(-2, -1))
        m = self.maps
        m[..., 0], m[..., 1], m[..., 2] = f[0].real, f[1].real, f[1].imag
        m[..., 3] = f[0].imag - self.sigma2 * f[0].real
        return m


class TorchDynamicStep:
    """:class:`NumpyDynamicStep`'s step in torch on static tensors (complex64), sources A -> B
    fixed at construction, so one call can be recorded in a ``torch.cuda.CUDAGraph``."""

    def __init__(self, torch, ref: NumpyDynamicStep, new_xz, old_xz, volume, radius, device):
        self.torch = torch
        t = lambda a, dt=None: torch.from_numpy(np.ascontiguousarray(a)).to(device=device, dtype=dt)  # noqa: E731
        f32, c64 = torch.float32, torch.complex64
        self.n, self.cell = ref.n, ref.cell
        self.hh, self.hp, self.ph, self.pp = (t(a, f32) for a in (ref.hh, ref.hp, ref.ph, ref.pp))
        self.kk, self.rate, self.sigma2, self.keep2 = (t(a, f32) for a in (ref.kk, ref.rate, ref.sigma2, ref.keep2))
        self.slope = t(ref.slope.astype(np.complex64), c64)
        self.minus = t(ref.minus, torch.long)
        n = ref.n
        self.c = torch.zeros((n, n), dtype=c64, device=device)
        self.maps = torch.zeros((n, n, 4), dtype=f32, device=device)
        self.origin = t(ref.origin, f32)
        self.new_xz, self.old_xz = t(new_xz, f32), t(old_xz, f32)
        self.volume = t(np.broadcast_to(np.asarray(volume, np.float64), (len(new_xz),)), f32)
        self.inv_a2 = 1.0 / radius**2
        half = min(int(math.ceil(CUTOFF * radius / ref.cell)) + 1, MAX_WINDOW)
        self.off = torch.arange(-half, half + 1, device=device)

    def _spread(self, xz, sign):
        torch, n, dx, o = self.torch, self.n, self.cell, self.origin
        ci = torch.round((xz - o) / dx).long()
        ii = ci[:, 0, None, None] + self.off[None, :, None]
        jj = ci[:, 1, None, None] + self.off[None, None, :]
        valid = (ii >= 0) & (ii < n) & (jj >= 0) & (jj < n)
        q = ((o[0] + ii * dx - xz[:, 0, None, None]) ** 2 + (o[1] + jj * dx - xz[:, 1, None, None]) ** 2) * self.inv_a2
        w = torch.where(valid & (q < CUTOFF * CUTOFF), torch.exp(-q), torch.zeros_like(q))
        total = w.sum(dim=(1, 2))
        scale = torch.where(total > 0, self.volume / total.clamp_min(1e-30) / (dx * dx), torch.zeros_like(total))
        flat = (ii.clamp(0, n - 1) * n + jj.clamp(0, n - 1)).expand_as(w).reshape(-1)
        h = torch.view_as_real(self.c).view(-1)
        h.index_add_(0, flat * 2, (w * (sign * scale)[:, None, None]).reshape(-1))

    def step(self):
        torch = self.torch
        self._spread(self.new_xz, 1.0)
        self._spread(self.old_xz, -1.0)
        self.c.mul_(self.keep2)
        spec = torch.fft.fft2(self.c)
        conj_minus = spec[self.minus][:, self.minus].conj()
        hs = (spec + conj_minus) * 0.5
        ps = (spec - conj_minus) * -0.5j
        h2 = hs * self.hh + ps * self.hp
        p2 = hs * self.ph + ps * self.pp
        self.c.copy_(torch.fft.ifft2(h2 + 1j * p2))
        ht = p2 * self.kk - h2 * self.rate
        f = torch.fft.ifft2(torch.stack([h2 + 1j * ht, h2 * self.slope]))
        self.maps[..., 0] = f[0].real
        self.maps[..., 1] = f[1].real
        self.maps[..., 2] = f[1].imag
        self.maps[..., 3] = f[0].imag - self.sigma2 * f[0].real


def _failure(exc: Exception) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0][:300] if text else ''}"


def _rel_l2(got, want) -> float:
    return float(np.linalg.norm(got - want) / max(np.linalg.norm(want), 1e-300))


def _maps_rel(got, want) -> float:
    """Largest relative L2 over the four maps."""
    return max(_rel_l2(got[..., c], want[..., c]) for c in range(4))


def _ww_step(layer, a, b, vol, rad):
    """The timed warpwater step: sources A -> B, one layer step, the maps at the state time."""
    def step():
        layer.move_volume_sources(b, vol, rad, a, vol)
        layer.step(1)
        layer.update(layer.state_time)
    return step


def accuracy(n: int, count: int, device, steps: int = ERROR_STEPS, baseline=None) -> dict:
    """The layer, the float64 numpy run and (optionally) ``baseline`` (a NumpyDynamicStep of the
    timed dtype) after ``steps`` steps of sources moving at VELOCITY from ``source_positions``:
    the first step's sources appear, each later one moves them by VELOCITY dt."""
    layer = make_layer(n, device)
    ref = NumpyDynamicStep(layer, np.complex128)
    runs = [ref] + ([baseline] if baseline is not None else [])
    p0 = source_positions(n, count)
    radius = RADIUS_CELLS * layer.cell
    vol = np.full(count, VOLUME)
    u = np.array(VELOCITY)
    pos = lambda k: (p0 + u * DT * k).astype(np.float32).astype(np.float64)  # noqa: E731
    for k in range(steps):
        old = None if k == 0 else pos(k - 1)
        if old is None:
            layer.move_volume_sources(pos(k), vol, radius)
        else:
            layer.move_volume_sources(pos(k), vol, radius, old, vol)
        layer.step(1)
        for r in runs:
            r.move_sources(pos(k), vol, radius, old)
            r.step()
    layer.update(layer.state_time)
    h, _ = layer.state_numpy()
    maps = layer.maps_numpy()
    out = {"error": _rel_l2(h, ref.c.real), "maps_error": _maps_rel(maps, ref.maps), "layer_maps": maps,
           "ref_maps": ref.maps.astype(np.float64)}
    if baseline is not None:
        out["baseline_error"] = _maps_rel(baseline.maps.astype(np.float64), maps)
    return out


def _capture_ms(step, device, repeats):
    from .fft_bench import time_warp_ms

    step()  # modules loaded, arrays in place
    with wp.ScopedCapture(device) as capture:
        step()
    return time_warp_ms(lambda: wp.capture_launch(capture.graph), device, repeats)


def _sources_ms(layer, a, b, vol, rad, device, repeats) -> float:
    """The sources' share of the step: ``move_volume_sources`` A -> B alone (CUDA graph and
    events on CUDA, wall elsewhere; NaN if that fails)."""
    def sources():
        layer.move_volume_sources(b, vol, rad, a, vol)
    try:
        return _capture_ms(sources, device, repeats) if device.is_cuda else time_ms(sources, device, repeats)
    except Exception:
        return float("nan")


def _torch_device(torch, device):
    """The torch device of a Warp device (CUDA ordinal kept; the CPU for the CPU)."""
    return torch.device(f"cuda:{device.ordinal}") if device.is_cuda else torch.device("cpu")


def _torch_ms(torch, layer, a, b, radius, repeats, device):
    """(graph ms, eager ms, note) of the torch step: graph replay (CUDA events) and eager (wall,
    synchronised); note says why the graph failed (graph ms NaN then)."""
    from .torch_ocean import capture_graph, events_ms

    tdev = _torch_device(torch, device)
    ref = NumpyDynamicStep(layer, np.complex64)
    step = TorchDynamicStep(torch, ref, b, a, VOLUME, radius, tdev)

    def eager_step():
        step.step()
        if tdev.type == "cuda":
            torch.cuda.synchronize(tdev)

    eager = time_host_ms(eager_step, repeats)
    try:
        with torch.cuda.device(tdev):
            graph = capture_graph(torch, step.step)
            return events_ms(torch, graph.replay, repeats), eager, None
    except Exception as exc:
        return float("nan"), eager, f"torch capture: {_failure(exc)}"


def _torch_check(torch, n, count, device):
    """Largest relative L2 of the torch step's maps against the layer's after ERROR_STEPS steps of
    the same sources A -> B from still water (one torch instance, eager)."""
    tdev = _torch_device(torch, device)
    layer = make_layer(n, device)
    a = source_positions(n, count)
    b = (a + np.array(VELOCITY) * DT).astype(np.float32).astype(np.float64)
    radius = RADIUS_CELLS * layer.cell
    vol = np.full(count, VOLUME)
    step = TorchDynamicStep(torch, NumpyDynamicStep(layer, np.complex64), b, a, VOLUME, radius, tdev)
    for _ in range(ERROR_STEPS):
        layer.move_volume_sources(b, vol, radius, a, vol)
        layer.step(1)
        step.step()
    layer.update(layer.state_time)
    return _maps_rel(step.maps.double().cpu().numpy(), layer.maps_numpy())


def _row(n, count, device, ms, baseline, base_ms, acc, **extra) -> dict:
    row = {"area": "dynamic", "case": f"step_{count}_sources", "quality": n, "quality_name": "N", "size": n * n,
           "device": str(device), "sources": count, "ms": ms, "baseline": baseline, "baseline_ms": base_ms,
           "speedup": base_ms / ms if ms > 0 else float("nan"), "error": acc["error"],
           "error_metric": f"relative L2 of h after {ERROR_STEPS} steps vs float64 numpy of the same solver",
           "maps_error": acc["maps_error"],
           "includes": "sources A->B (move_volume_sources) + absorb + FFT + exact mode step + IFFT + 4 sampler maps",
           **extra}
    if n in GOALS_MS:
        row["goal"] = f"<= {GOALS_MS[n]} ms (H100)"
        row["pass"] = bool(ms <= GOALS_MS[n]) if device.is_cuda and math.isfinite(ms) else None
    return row


def step_rows(n, count, device, repeats, torch=None, torch_note=None) -> list[dict]:
    layer = make_layer(n, device)
    a_np = source_positions(n, count)
    b_np = (a_np + np.array(VELOCITY) * DT).astype(np.float32).astype(np.float64)
    radius = RADIUS_CELLS * layer.cell
    a = wp.array(a_np.astype(np.float32), dtype=wp.vec2, device=device)
    b = wp.array(b_np.astype(np.float32), dtype=wp.vec2, device=device)
    vol = wp.array(np.full(count, VOLUME, np.float32), dtype=float, device=device)
    rad = wp.array(np.full(count, radius, np.float32), dtype=float, device=device)
    step = _ww_step(layer, a, b, vol, rad)
    layer.update(0.0)
    extra = {}
    eager = time_ms(step, device, repeats)
    extra["sources_ms"] = _sources_ms(layer, a, b, vol, rad, device, repeats)
    if not device.is_cuda:
        base = NumpyDynamicStep(layer, np.complex64)

        def base_step():
            base.move_sources(b_np, VOLUME, radius, a_np)
            base.step()

        base_ms = time_host_ms(base_step, repeats)
        acc = accuracy(n, count, device, baseline=NumpyDynamicStep(layer, np.complex64))
        return [_row(n, count, device, eager, "numpy.fft complex64, same solver and sources (wall)", base_ms, acc,
                     timing="wall, device synchronised", baseline_error=acc["baseline_error"],
                     baseline_error_metric="largest relative L2 of the 4 maps, baseline vs warpwater", **extra)]
    ms, timing = eager, "eager launches, wall, device synchronised"
    try:
        ms = _capture_ms(step, device, repeats)
        timing = "CUDA graph (wp.ScopedCapture) replay, CUDA events"
    except Exception as exc:
        extra["failure"] = f"warpwater capture: {_failure(exc)}"
    extra["ms_eager"] = eager
    acc = accuracy(n, count, device)
    base_ms, baseline = float("nan"), "torch.fft (cuFFT), same solver and sources"
    if torch is None:
        extra["failure"] = (extra.get("failure", "") + f" {torch_note}").strip()
    else:
        try:
            base_ms, extra["baseline_ms_eager"], note = _torch_ms(torch, layer, a_np, b_np, radius, repeats, device)
            if note:
                extra["failure"] = (extra.get("failure", "") + " " + note).strip()
                base_ms = extra["baseline_ms_eager"]
                baseline += " (eager, wall)"
            else:
                baseline += ", torch.cuda.CUDAGraph (CUDA events)"
            extra["baseline_error"] = _torch_check(torch, n, count, device)
            extra["baseline_error_metric"] = "largest relative L2 of the 4 maps, torch vs warpwater"
        except Exception as exc:
            extra["failure"] = (extra.get("failure", "") + f" torch: {_failure(exc)}").strip()
    return [_row(n, count, device, ms, baseline, base_ms, acc, timing=timing, **extra)]


def frame_row(device, repeats, quick=False) -> dict:
    """Cost of adding the layer to a rendered frame: a sum-of-sines sea meshed and ray-traced per
    frame (render bench's ocean frame, max_bounces 1) with LayeredWaves([sea, dynamic]) against
    the sea alone, same camera; 30 frames/s, so the layer takes two 1/60 s steps and writes its
    maps each frame. Error: max |(layered - base) surface heights - the layer's sampled h| / max
    |h| (the layer reaches the frame's mesh, to float32 rounding)."""
    from ..render import Renderer, RenderScene, RenderWater
    from ..surface import WaterSurface
    from ..waves import LayeredWaves, SineWaves, WaveSet
    from . import render_bench as rb

    w, h = (32, 18) if quick else ((1920, 1080) if device.is_cuda else (160, 90))
    res = 33 if quick else (513 if device.is_cuda else 129)
    grid = 64 if quick else (512 if device.is_cuda else 128)
    waves = WaveSet(wavelength=[9.0, 5.3, 3.1, 1.7], amplitude=[0.12, 0.06, 0.03, 0.012],
                    direction=[10.0, 50.0, -35.0, 80.0])
    scene = rb.flat_scene(device)
    cam = rb._camera(w, h)
    renderer = Renderer(w, h, device, max_bounces=1)
    dyn = DynamicWaves(size=32.0, resolution=grid, center=(0.0, 15.0), dt=DT, damping=DAMPING, start_time=0.0,
                       device=device)
    dyn.add_impulse(0.0, 15.0, radius=1.0, strength=0.2)
    surfaces, times = [], []
    for model in (SineWaves(waves), LayeredWaves([SineWaves(waves), dyn])):
        surf = WaterSurface(model, size=(60.0, 60.0), resolution=(res, res), center=(0.0, 25.0), device=device)
        surf.update(0.0)
        water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest)
        frame_scene = RenderScene([scene.meshes[0]], water, scene.sun, scene.environment)
        clock = {"t": 0.0}

        def frame(surf=surf, water=water, frame_scene=frame_scene, clock=clock):
            clock["t"] += 1.0 / 30.0
            surf.update(clock["t"])
            water.time = clock["t"]
            renderer.render(frame_scene, cam, buffers=False)

        times.append(time_ms(frame, device, repeats))
        surfaces.append((surf, clock))
    (base, cb), (lay, cl) = surfaces
    t = max(cb["t"], cl["t"])
    base.update(t)
    lay.update(t)
    rest = lay.rest.numpy()[:, [0, 2]].astype(np.float64)
    dh = lay.points.numpy()[:, 1].astype(np.float64) - base.points.numpy()[:, 1].astype(np.float64)
    want = dyn.evaluate(rest, t, device=device).numpy()["displacement"][:, 1].astype(np.float64)
    err = float(np.abs(dh - want).max() / max(np.abs(want).max(), 1e-30))
    return {"area": "dynamic", "case": "frame_layered", "quality": grid, "quality_name": "N", "size": w * h,
            "width": w, "height": h, "device": str(device), "ms": times[1],
            "baseline": "the same frame with the base sea alone", "baseline_ms": times[0],
            "speedup": times[0] / times[1], "added_ms": times[1] - times[0], "error": err,
            "error_metric": "max |dh(layered - base mesh) - layer h| / max |layer h|",
            "includes": f"WaterSurface.update ({res}^2 mesh, layer: 2 steps + maps) + BVH refit + "
                        f"ray-traced colour {w}x{h}, max_bounces 1"}


def run(device=None, repeats=10, quick=False):
    device = resolve_device(device)
    sizes = (64, 128) if quick else (256, 512, 1024)
    torch, torch_note = None, None
    if device.is_cuda:
        try:
            import torch  # noqa: F811
        except Exception as exc:  # ImportError, or a broken CUDA install's OSError
            torch_note = f"torch is not importable ({_failure(exc)}): the torch baseline is skipped"
    rows = []
    for n in sizes:
        for count in SOURCE_COUNTS:
            try:
                rows += step_rows(n, count, device, repeats, torch, torch_note)
            except Exception as exc:
                nan = float("nan")
                rows.append(_row(n, count, device, nan, "n/a", nan, {"error": nan, "maps_error": nan},
                                 failure=_failure(exc)))
    try:
        rows.append(frame_row(device, repeats, quick))
    except Exception as exc:
        nan = float("nan")
        rows.append({"area": "dynamic", "case": "frame_layered", "quality": 0, "quality_name": "N", "size": 0,
                     "device": str(device), "ms": nan, "baseline": "base sea alone", "baseline_ms": nan,
                     "speedup": nan, "error": nan, "error_metric": "n/a", "failure": _failure(exc)})
    if torch_note:
        print(f"dynamic: {torch_note}")
    return rows


def format_goals(rows) -> str:
    """The rows with a goal (pass / fail / n/a off CUDA) and every failure, one line each ('' when none)."""
    return goal_lines(rows, lambda r: f"{r['ms']:.4f} ms ({r['goal']}; {r.get('timing', '')})")
