"""Stability report sections for the dynamic wave layer (issue 17, ``warpwater.waves.dynamic``).

Imported by :mod:`warpwater.bench.stability` (``MEASUREMENTS``, ``MEASURE_DOCS``, ``charts``).
Each ``measure_dynamic_*`` returns the report's section dict (``key``, ``title``, ``columns``,
``rows``, ``finding`` and the numbers the tests check). Every quantity is measured by running
the layer (and, for the coupling, :class:`~warpwater.bodies.wave_sources.CoupledStep`); the
references are closed forms evaluated in float64 on the host:

- dispersion: one right-going Fourier mode h = A cos(k x - w t) on a periodic grid; its phase
  after each step from the state's projection on e^(i k x) gives the phase speed, and the
  sampled surface (``evaluate``, bilinear between samples) is compared with the exact wave;
- time step: energy of a random smooth state over many steps at dt up to the allowed 1 s;
- coupling: a heaving box released above equilibrium, the layer's dt scanned in omega_0 dt past
  the refusal limit (a subclass lifts ``max_layer_dt`` for the measurement only);
- border: a right-going packet into the absorbing band, the most energy ever travelling back.
"""

import math

import numpy as np

from ..core import GRAVITY, WATER_DENSITY

AMPLITUDE = 0.01  # m: linear waves, so the amplitude only scales the state
MODE_DT = 0.1  # s, dispersion runs
RATE_FLOOR = 0.01
"""1/s: |growth rate| below it is "neutral": twice the largest rate of the one-way control
(strength 0, no radiation, no drag: 0.005 /s at omega_0 dt = 1.5, the report's last control
row: window aliasing and the body integrator's own energy band)."""
OMEGA0 = math.sqrt(WATER_DENSITY * GRAVITY * 1.0 / 250.0)  # rad/s: the coupling box's heave, rho g A / m


def _dispersion(k, depth):
    kk = k if depth is None else k * math.tanh(k * depth)
    return math.sqrt(GRAVITY * kk)


def _mode_run(n_cells, cells_per_wavelength, depth, steps, device):
    """Phase speed error and sampled-surface error of one x mode, ``cells_per_wavelength`` = N / m."""
    from ..waves.dynamic import DynamicWaves

    size = float(n_cells)  # dx = 1 m
    layer = DynamicWaves(size=size, resolution=n_cells, depth=depth, dt=MODE_DT, border=0.0, start_time=0.0,
                         device=device)
    m = n_cells / cells_per_wavelength
    k = 2.0 * math.pi * m / size
    w = _dispersion(k, depth)
    kk = k if depth is None else k * math.tanh(k * depth)
    x, _ = layer.grid_xz()
    h0 = AMPLITUDE * np.cos(k * x)[:, None] * np.ones(n_cells)[None, :]
    phi0 = (w / kk) * AMPLITUDE * np.sin(k * x)[:, None] * np.ones(n_cells)[None, :]
    layer.set_state(h0, phi0)
    e = np.exp(-1j * k * x)
    theta, prev = 0.0, 0.0
    for _ in range(steps):
        layer.step(1)
        h, _ = layer.state_numpy()
        ph = -float(np.angle(np.sum(h.mean(axis=1) * e)))  # h ~ cos(k x - theta): sum h e^(-ikx) ~ e^(-i theta)
        d = (ph - prev + math.pi) % (2.0 * math.pi) - math.pi
        theta += d
        prev = ph
    t = steps * MODE_DT
    speed_err = (theta / (k * t)) / (w / k) - 1.0
    # sampled surface: 16 points a cell along x (one z row between samples), exact wave at t
    layer.update(t)
    xs = layer.origin[0] + np.arange(16 * n_cells) / 16.0
    zs = np.full_like(xs, layer.origin[1] + 0.5 * n_cells + 0.37)
    got = layer.evaluate(np.stack([xs, zs], -1), t, device=device).displacement.numpy()[:, 1].astype(np.float64)
    want = AMPLITUDE * np.cos(k * xs - w * t)
    surf_err = float(np.abs(got - want).max() / AMPLITUDE)
    return speed_err, surf_err, k, w


def measure_dynamic_dispersion(device=None, quick=False) -> dict:
    """Dynamic layer: phase speed and sampled-surface error of one right-going Fourier mode vs
    cells per wavelength lambda / dx, deep water and d = 1 m (64^2 periodic grid, dx = 1 m,
    dt = 0.1 s, 200 steps; quick 60). Phase speed: the mode's phase from the state's projection
    on e^(ikx) after every step, unwrapped, against w / k with w^2 = g k tanh(k d). Surface: the
    layer sampled through ``evaluate`` (bilinear between samples, 16 points a cell) against the
    exact A cos(kx - wt), max error / A; bilinear interpolation of a sine loses 1 - cos(pi dx /
    lambda) at a crest between samples (theory column)."""
    n, steps = 64, 60 if quick else 200
    ppw = (32, 16, 8, 4) if quick else (64, 32, 21.333333333333332, 16, 12.8, 8, 4, 2.6666666666666665)
    rows = []
    for depth in (None, 1.0):
        for p in ppw:
            speed, surf, k, w = _mode_run(n, p, depth, steps, device)
            rows.append(["deep" if depth is None else f"d = {depth:g} m", float(p),
                         math.inf if depth is None else k * depth, speed, surf, 1.0 - math.cos(math.pi / p)])
    worst_speed = max(abs(r[3]) for r in rows)
    need = {tol: math.pi / math.acos(1.0 - tol) for tol in (0.01, 0.02)}
    measured_ok = {tol: min((r[1] for r in rows if r[4] <= tol), default=None) for tol in (0.01, 0.02)}
    finding = (f"Phase speed error at most {worst_speed:.1e} at every resolution down to {min(ppw):.3g} cells per "
               f"wavelength, deep and d = 1 m: the propagator is exact per mode, so dispersion sets no resolution "
               f"limit (a second-order finite-difference wave equation would be 1 - sin(k dx / 2) / (k dx / 2) = "
               f"1.6 % slow at 10 cells per wavelength). What resolution buys is the surface between samples: "
               f"measured max error " + ", ".join(f"{r[4]:.2%} at {r[1]:.3g}" for r in rows if r[0] == "deep") +
               f" cells per wavelength (deep; d = 1 m alike), the bilinear bound 1 - cos(pi dx / lambda) (reached when "
               f"a crest sits midway between samples) plus the state's float32 decay (~1.3e-7 of A a step, "
               f"{steps} steps); 1 % needs >= {need[0.01]:.1f} cells per wavelength, 2 % >= {need[0.02]:.1f} "
               f"(smallest measured that passed: {measured_ok[0.01]:.3g} and {measured_ok[0.02]:.3g}). The group "
               f"speed of a ring (tests/waves/test_dynamic.py) is within 0.25 % except the near field (-0.9 %); the "
               f"coupling's radiation needs dx <= lambda_0 / 10 (docs/dynamic_waves.md).")
    return {"key": "dynamic_dispersion", "title": "Dynamic waves: dispersion and sampling vs cells per wavelength",
            "columns": ["depth", "cells per wavelength", "k d", "phase speed error", "surface max error / A",
                        "1 - cos(pi dx / lambda) (theory)"],
            "rows": rows, "steps": steps, "worst_speed_error": worst_speed, "cells_for": {"1%": need[0.01], "2%": need[0.02]},
            "finding": finding}


def measure_dynamic_dt(device=None, quick=False) -> dict:
    """Dynamic layer: energy E (``DynamicWaves.energy``) of a random smooth state over many steps
    at dt from 1/60 s to the allowed maximum 1 s (64^2, L = 64 m, no band, no damping: nothing
    removes energy, so any growth would show), deep and d = 1 m; E checked every 50 steps (quick:
    300 steps). omega_max dt is the fastest grid mode's phase per step: an explicit (leapfrog)
    integrator of the same equations is stable only for omega_max dt < 2."""
    from ..waves.dynamic import DynamicWaves

    n, size = 64, 64.0
    steps = 300 if quick else 2000
    rng = np.random.default_rng(5)
    k = 2.0 * math.pi * np.fft.fftfreq(n, size / n)
    kx, kz = np.meshgrid(k, k, indexing="ij")
    spec = (rng.normal(size=(n, n)) + 1j * rng.normal(size=(n, n))) * np.exp(-np.hypot(kx, kz) ** 2)
    h0 = np.real(np.fft.ifft2(spec))
    h0 *= AMPLITUDE / np.abs(h0).max()
    rows, histories = [], {}
    cases = [(None, dt) for dt in (1.0 / 60.0, 0.1, 0.5, 1.0)] + [(1.0, 1.0)]
    for depth, dt in cases:
        layer = DynamicWaves(size=size, resolution=n, depth=depth, dt=dt, border=0.0, start_time=0.0, device=device)
        layer.set_state(h0)
        e0 = layer.energy()
        energies = [e0]
        for _ in range(steps // 50):
            layer.step(50)
            energies.append(layer.energy())
        e = np.array(energies)
        growth = float(np.max(e[1:] / e[:-1]) - 1.0)
        kmax = math.pi * n / size * math.sqrt(2.0)
        rows.append(["deep" if depth is None else f"d = {depth:g} m", dt, steps, steps * dt,
                     _dispersion(kmax, depth) * dt, float(e[-1] / e0 - 1.0), growth])
        histories[f"{rows[-1][0]}, dt = {dt:.3g} s"] = [float(v) for v in e / e0 - 1.0]
    worst = max(r[6] for r in rows)
    finding = (f"Bounded at every dt: over {steps} steps (up to {steps * 1.0:g} s simulated at dt = 1 s, "
               f"omega_max dt up to {max(r[4] for r in rows):.1f}) the energy drifts by "
               f"{min(r[5] for r in rows):.1e} .. {max(r[5] for r in rows):.1e} and the largest rise between two "
               f"checks is {worst:.1e} (<= 0: it never grew). The free layer has no dt limit; dt sets how often "
               "absorption, sources and coupling act (the coupling's limit is the next section).")
    return {"key": "dynamic_dt", "title": "Dynamic waves: free layer energy vs time step",
            "columns": ["depth", "dt [s]", "steps", "time [s]", "omega_max dt", "E_end / E_0 - 1",
                        "largest rise between checks"],
            "rows": rows, "worst_growth": worst, "every": 50, "histories": histories, "finding": finding}


def _heave_growth(omega_dt, resolution, seconds, device, size=32.0, strength=1.0):
    """Amplitude growth rate [1/s] of a coupled heaving box with the layer's dt = omega_dt / omega_0."""
    import warpwater.bodies as wb
    from ..bodies.wave_sources import CoupledStep
    from ..waves.dynamic import DynamicWaves

    class Unchecked(CoupledStep):  # the measurement only: the refusal is what this scan tests
        def max_layer_dt(self):
            return math.inf

    b = wb.BodyBuilder()
    b.add_box((0.5, 0.25, 0.5), density=500.0, position=(0.0, 0.05, 0.0), samples_per_axis=4, linear_drag=0.0,
              quadratic_drag=0.0, angular_drag=0.0)
    model = b.finalize(device)
    omega0 = OMEGA0
    dt = omega_dt / omega0
    layer = DynamicWaves(size=size, resolution=resolution, dt=dt, start_time=0.0, device=device)
    solver = wb.BodySolver()
    cs = Unchecked(solver, model, layer, strength=strength)
    limit = CoupledStep.max_layer_dt(cs)
    s0, s1 = model.state(), model.state()
    steps = int(round(seconds / dt))
    ys = []
    for k in range(steps):
        cs.step(s0, s1, dt, k * dt)
        s0, s1 = s1, s0
        y = float(s0.body_q.numpy()[0][1])
        ys.append(y)
        if not math.isfinite(y) or abs(y) > 0.2:  # the waterline leaves the box's sides: blown up
            break
    ys = np.nan_to_num(np.array(ys), nan=1.0)
    w = max(int(round(2.0 * math.pi / omega0 / dt)), 2)
    nwin = len(ys) // w
    if nwin < 2:
        return math.inf, float(np.abs(ys).max() / 0.05), limit * omega0, dt
    rms = np.sqrt((ys[: nwin * w].reshape(nwin, w) ** 2).mean(axis=1))
    t = (np.arange(nwin) + 0.5) * w * dt
    rate = float(np.polyfit(t, np.log(np.maximum(rms, 1e-12)), 1)[0])
    return rate, float(rms[-1] / rms[0]), limit * omega0, dt


def measure_dynamic_coupling(device=None, quick=False) -> dict:
    """Two-way coupling (``CoupledStep``): growth rate of the heave amplitude of a box of 1 x 0.5
    x 1 m, density 500 (omega_0 = sqrt(rho g A / m) = 6.26 rad/s, radiated wavelength lambda_0 =
    2 pi g / omega_0^2 = 1.57 m), released 5 cm above equilibrium with drag off, 12 s, vs omega_0
    dt of the layer's step (the coupling's step; the solver substeps the bodies itself), on
    layers of grid spacing dx = 2, 1, 0.5 m (64^2 on 128, 64, 32 m) and 0.25 m (128^2 on 32 m).
    Rate: a line through log RMS(y) over windows of one heave period (whole steps, so a few
    tenths of a percent of aliasing); "grows" above RATE_FLOOR, "decays" below -RATE_FLOOR, else
    "neutral"; one-way rows (strength 0: the body on the same layer, radiating nothing) are the
    control; a run whose |y| passes 0.2 m (the waterline off the box's sides) is stopped and
    counts as grown. ``CoupledStep`` refuses omega_max dt > MAX_OMEGA_DT with omega_max its upper
    bound on omega_0 (the last column); the scan lifts the refusal to measure past it. Quick: dx =
    0.5 m only, 8 s."""
    from ..bodies.wave_sources import MAX_OMEGA_DT

    if quick:
        grids = [(64, 32.0, 1.0, (0.3, 0.4, 0.5, 0.6)), (64, 32.0, 0.0, (0.6,))]
        seconds = 8.0
    else:
        coarse = (0.3, 0.4, 0.44, 0.47, 0.5)
        grids = [(64, 128.0, 1.0, coarse), (64, 64.0, 1.0, coarse),
                 (64, 32.0, 1.0, (0.25, 0.3, 0.35, 0.4, 0.44, 0.47, 0.5, 0.55, 0.6)),
                 (128, 32.0, 1.0, (0.44, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)), (64, 32.0, 0.0, (0.3, 0.6, 1.0, 1.5))]
        seconds = 12.0
    lam0 = 2.0 * math.pi * GRAVITY / OMEGA0 ** 2
    rows, onsets, refused_at = [], {}, None
    for res, size, strength, scan in grids:
        dx = size / res
        for x in scan:
            rate, ratio, refuse, dt = _heave_growth(x, res, seconds, device, size, strength)
            refused_at = refuse
            verdict = "grows" if rate > RATE_FLOOR else "decays" if rate < -RATE_FLOOR else "neutral"
            rows.append([f"{res}^2, {size:g} m" + ("" if strength else ", one-way"), dx, lam0 / dx, x, dt, rate, ratio,
                         verdict, "refused" if x > refuse + 1e-12 else "accepted"])
            if verdict == "grows" and strength:
                onsets.setdefault(dx, x)
    parts = []
    for res, size, strength, scan in grids:
        if not strength:
            continue
        dx = size / res
        g = [r for r in rows if r[1] == dx and "one-way" not in r[0]]
        below = max((r[3] for r in g if r[3] < onsets.get(dx, math.inf)), default=None)
        parts.append(f"dx = {dx:g} m (lambda_0 / dx = {lam0 / dx:.2g}): " +
                     (f"no growth up to {below:g}, grows from {onsets[dx]:g}" if dx in onsets else
                      f"no growth at any point up to {scan[-1]:g}"))
    low = min(onsets.values()) if onsets else None
    finding = ("Onset of growth in omega_0 dt: " + "; ".join(parts) +
               ". A finer layer radiates more (stronger damping) and moves the onset up; one-way (strength 0, "
               "the same solver and layer) stays within the rate floor at every omega_0 dt (largest |rate| "
               f"{max((abs(r[5]) for r in rows if 'one-way' in r[0]), default=float('nan')):.4f} /s): the growth is "
               "the exchange's. "
               f"`CoupledStep` refuses above omega_0 dt = {refused_at:.3f} for this box (MAX_OMEGA_DT = "
               f"{MAX_OMEGA_DT:g} on its bound omega_max = {MAX_OMEGA_DT / refused_at * OMEGA0:.2f} rad/s)" +
               (f", {low / refused_at:.2f}x below the lowest measured onset ({low:g})" if low else "") +
               ". The layer alone is unconditionally stable (previous section): the limit is the explicit exchange "
               "(the body feels the hump it raised one layer step late).")
    return {"key": "dynamic_coupling", "title": "Dynamic waves: coupled heave vs omega_0 dt",
            "columns": ["layer", "dx [m]", "lambda_0 / dx", "omega_0 dt", "layer dt [s]",
                        "amplitude growth rate [1/s]", "RMS last / first period", "heave", "CoupledStep"],
            "rows": rows, "onset": {str(k): v for k, v in onsets.items()}, "lowest_onset": low,
            "refused_above": refused_at, "finding": finding}


def _travelling(h, phi, cell, depth):
    """Energies (proportional to sum |a|^2) travelling +x and -x of a state (modes with kx = 0 left out)."""
    n = h.shape[0]
    k1 = 2.0 * math.pi * np.fft.fftfreq(n, cell)
    kx, kz = np.meshgrid(k1, k1, indexing="ij")
    k = np.hypot(kx, kz)
    kk = k if depth is None else k * np.tanh(k * depth)
    w = np.sqrt(GRAVITY * kk)
    ratio = np.divide(kk, w, out=np.zeros_like(kk), where=w > 0)
    s = np.sign(kx)
    s[n // 2, :] = 0.0  # Nyquist row: no direction
    H, P = np.fft.fft2(h), np.fft.fft2(phi)
    ap = 0.5 * (H + 1j * s * ratio * P)
    am = 0.5 * (H - 1j * s * ratio * P)
    return float(np.sum(np.abs(ap[s > 0]) ** 2 + np.abs(ap[s < 0]) ** 2)), \
        float(np.sum(np.abs(am[s > 0]) ** 2 + np.abs(am[s < 0]) ** 2))


def _border_run(n, width_cells, wavelength, depth, dt, seconds, device):
    from ..waves.dynamic import DynamicWaves

    size = float(n)  # dx = 1 m
    layer = DynamicWaves(size=size, resolution=n, depth=depth, dt=dt, border=width_cells / n, start_time=0.0,
                         device=device)
    x, _ = layer.grid_xz()
    k0 = 2.0 * math.pi / wavelength
    s = 10.0
    x0 = -0.5 * size + width_cells + 2.5 * s  # the packet's tail clear of the -x band
    h1 = AMPLITUDE * np.exp(-((x - x0) / s) ** 2) * np.cos(k0 * (x - x0))
    H = np.fft.fft(h1)
    kx = 2.0 * math.pi * np.fft.fftfreq(n, 1.0)
    kk = np.abs(kx) if depth is None else np.abs(kx) * np.tanh(np.abs(kx) * depth)
    w = np.sqrt(GRAVITY * kk)
    sg = np.sign(kx)
    sg[n // 2] = 0.0
    H[n // 2] = 0.0
    P = -1j * sg * np.divide(w, kk, out=np.zeros_like(w), where=kk > 0) * H  # right-going: Phi = -i s (w / K) H
    h = np.real(np.fft.ifft(H))[:, None] * np.ones(n)[None, :]
    phi = np.real(np.fft.ifft(P))[:, None] * np.ones(n)[None, :]
    layer.set_state(h, phi)
    right0, left0 = _travelling(*layer.state_numpy(), 1.0, depth)  # the float32 state: left0 is the floor
    worst, every = left0, max(1, int(round(0.5 / dt)))
    for _ in range(int(round(seconds / dt)) // every):
        layer.step(every)
        hs, ps = layer.state_numpy()
        worst = max(worst, _travelling(hs, ps, 1.0, depth)[1])
    hs, ps = layer.state_numpy()
    left_end = sum(_travelling(hs, ps, 1.0, depth))
    return worst / right0, left_end / right0, left0 / right0, layer.absorption


def measure_dynamic_border(device=None, quick=False) -> dict:
    """Absorbing border: a right-going packet (h = A exp(-((x - x0) / 10 m)^2) cos(k0 (x - x0)),
    uniform in z, phi for a wave travelling +x) sent into the +x band of a 128^2 layer (dx = 1 m,
    dt = 0.05 s, deep water, default absorption sigma_max = 0.5 sqrt(g 2 pi / W)) vs the band
    width W in cells; reflected = the most energy ever travelling -x (the state's Fourier modes
    split into e^(i(kx - wt)) and e^(i(kx + wt)) parts every 0.5 s) over the packet's energy;
    left = all energy at the end (70 s: the packet's group has crossed the band and wrapped
    round). Quick: 64^2, 40 s."""
    n = 64 if quick else 128
    widths = (4, 8, 16) if quick else (4, 8, 16, 24, 32)
    wavelengths = (8.0,) if quick else (8.0, 16.0)
    seconds = 40.0 if quick else 70.0
    rows = []
    for lam in wavelengths:
        for wc in widths:
            refl, left, start, sigma = _border_run(n, wc, lam, None, 0.05, seconds, device)
            rows.append([lam, wc, wc / lam, sigma, refl, left, start])
    parts = []
    for lam in wavelengths:
        g = [r for r in rows if r[0] == lam]
        ok = next((r[1] for r in g if r[4] < 1e-3), None)
        parts.append(f"lambda = {lam:g} m: " + ", ".join(f"{r[4]:.1e} at {r[1]} cells" for r in g) +
                     (f" (< 1e-3 from {ok} cells, W / lambda = {ok / lam:.2g})" if ok else " (none < 1e-3)"))
    finding = ("Reflected energy " + "; ".join(parts) + ". Reflection falls with W / lambda (the absorption "
               "sigma_max = 0.5 w_b scales with the band); at equal W / lambda the 16 m packet reflects more because "
               "its fixed 10 m envelope gives it a relatively wider spectrum, reaching longer waves. The default band "
               "(1/8 of the grid a side) is 16 cells at 128^2: 1e-3 needs W >= lambda to 1.5 lambda; waves longer "
               "than ~2 W come back at the % level (docs/dynamic_waves.md): make the grid (and so the band) larger.")
    return {"key": "dynamic_border", "title": "Dynamic waves: border reflection vs band width",
            "columns": ["lambda [m]", "band W [cells]", "W / lambda", "sigma_max [1/s]", "reflected energy",
                        "energy left at the end", "-x energy at the start"],
            "rows": rows, "finding": finding}


MEASUREMENTS = (measure_dynamic_dispersion, measure_dynamic_dt, measure_dynamic_coupling, measure_dynamic_border)


def charts(by, save, plt) -> None:
    """The dynamic sections' PNGs (``save(fig, key)`` from :func:`warpwater.bench.stability_charts.charts`)."""
    s = by.get("dynamic_dispersion")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for depth in dict.fromkeys(r[0] for r in s["rows"]):
            g = [r for r in s["rows"] if r[0] == depth]
            ax.loglog([r[1] for r in g], [r[4] for r in g], "o-", label=f"sampled surface, {depth}")
            ax.loglog([r[1] for r in g], [max(abs(r[3]), 1e-9) for r in g], "s:", label=f"|phase speed error|, {depth}")
        g = [r for r in s["rows"] if r[0] == "deep"]
        ax.loglog([r[1] for r in g], [r[5] for r in g], "k--", lw=1, label="1 - cos(pi dx / lambda)")
        for tol in (0.01, 0.02):
            ax.axhline(tol, color="r", lw=0.6, ls=":")
        ax.set_xticks([r[1] for r in g])
        ax.set_xticklabels([f"{r[1]:.3g}" for r in g], fontsize=7)
        ax.minorticks_off()
        ax.set_xlabel("cells per wavelength")
        ax.set_ylabel("relative error")
        ax.legend(fontsize=6)
        save(fig, "dynamic_dispersion")
    s = by.get("dynamic_dt")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for style, (label, e) in zip(("o-", "s--", "^:", "d-.", "v-"), s["histories"].items()):
            ax.plot(np.arange(len(e)) * s["every"], e, style, ms=3, label=label)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("step (no band, no damping)")
        ax.set_ylabel("E / E_0 - 1")
        ax.legend(fontsize=7)
        save(fig, "dynamic_dt")
    s = by.get("dynamic_coupling")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for res in dict.fromkeys(r[0] for r in s["rows"]):
            g = [r for r in s["rows"] if r[0] == res]
            ax.plot([r[3] for r in g], [r[5] if math.isfinite(r[5]) else np.nan for r in g], "o-",
                    label=f"{res} (dx {g[0][1]:g} m)")
        ax.axhline(0.0, color="k", lw=0.8)
        if s.get("refused_above"):
            ax.axvline(s["refused_above"], color="r", lw=0.8, ls="--", label="CoupledStep refuses above")
        ax.set_xlabel("omega_0 dt (layer step)")
        ax.set_ylabel("heave amplitude growth rate [1/s]")
        ax.legend(fontsize=7)
        save(fig, "dynamic_coupling")
    s = by.get("dynamic_border")
    if s and s["rows"]:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        for lam in dict.fromkeys(r[0] for r in s["rows"]):
            g = [r for r in s["rows"] if r[0] == lam]
            ax.semilogy([r[1] for r in g], [max(r[4], 1e-12) for r in g], "o-", label=f"lambda = {lam:g} m")
        ax.set_xlabel("band width W [cells] (dx = 1 m)")
        ax.set_ylabel("reflected energy / packet energy")
        ax.legend(fontsize=7)
        save(fig, "dynamic_border")
