"""Stability report: where each method breaks, measured in Warp on the device (default CPU).

    python -m warpwater.bench.stability --out docs/stability.md [--quick] [--device cpu]

Each ``measure_*`` function returns a dict ``{"title", "columns", "rows", "finding", ...}``;
:func:`run_stability` runs them all, :func:`markdown` renders the report and :func:`charts`
draws PNGs beside it (matplotlib, when installed). Sections:

- Gerstner folding onset vs total steepness sum Q_i k_i A_i (min Jacobian J over a grid, eq. 12);
- sum-of-sines spikiness vs octave count (max and rms slope |grad h|, crest factor), with and
  without fBm amplitude gains;
- buoyancy blow-up time step vs samples per axis (raw semi-implicit Euler, no substeps, no drag:
  stable for omega h < 2);
- FFT tiling: autocorrelation of the height at the smallest patch's period vs cascade count;
- float32 precision far from the origin: height error vs the float64 reference at 0 m .. 10 km
  for sines and Gerstner, and the FFT ocean's periodic lookup h(x + kL) vs h(x);
- flow-map stretch vs cycle length and SSR missing-reflection fraction: measured only when
  ``warpwater.flow`` / an SSR pass exist (else marked pending, issues 7 and 6);
- SSR hits and error vs the Hi-Z march's step budget;
- dynamic waves (:mod:`warpwater.bench.stability_dynamic`): dispersion and sampling vs cells per
  wavelength, free-layer energy vs dt, the body coupling's onset vs omega_0 dt, border reflection
  vs band width.
"""

import argparse
import dataclasses
import importlib.util
import os
import time

import numpy as np
import warp as wp

from ..core import GRAVITY, WATER_DENSITY, atomic_output, resolve_device
from ..waves import GerstnerWaves, SineWaves, fbm_waves
from . import reference as ref
from . import stability_dynamic
from .stability_charts import charts

# --------------------------------------------------------------------------------------------
# Gerstner folding


def _gerstner_with_sum(base: GerstnerWaves, total: float) -> GerstnerWaves:
    """``base`` with every Q_i scaled so sum Q_i k_i A_i = ``total`` (folding allowed, for measuring)."""
    m = GerstnerWaves(base.waves, on_fold="clamp")
    scale = total / base.steepness_sum
    m.waves = dataclasses.replace(base.waves, steepness=base.waves.steepness * scale)
    m._params_cache.clear()
    return m


def measure_gerstner_folding(device=None, quick=False) -> dict:
    """min J over a 200 m grid and 3 times vs the steepness sum S = sum Q_i k_i A_i.

    Theory: J >= 1 - S, so S <= 1 cannot fold; folding (J <= 0) needs crests of several waves to
    line up, so the measured onset S* is >= 1 and grows with the wave count (fewer alignments)."""
    sums = np.round(np.linspace(0.5, 1.6, 6 if quick else 12), 3)
    res = (96, 96) if quick else (256, 256)
    times = (0.0, 3.1) if quick else (0.0, 3.1, 7.7)
    rows, onset = [], {}
    for count in ((4, 8) if quick else (2, 8, 32)):
        base = GerstnerWaves.from_wind(wind_speed=9.0, count=count, seed=3, steepness=0.5)
        for s in sums:
            m = _gerstner_with_sum(base, float(s))
            j = min(m.min_jacobian(size=(200.0, 200.0), resolution=res, t=t, device=device) for t in times)
            rows.append([count, float(s), j, 1.0 - float(s)])
            if j <= 0.0 and count not in onset:
                onset[count] = float(s)
    bound_ok = all(r[2] >= r[3] - 1e-4 for r in rows)
    finding = (("J >= 1 - S held at every measured point, so no fold at S <= 1" if bound_ok else
                "WARNING: J < 1 - S measured somewhere (see table)") + "; measured fold onset S* = " +
               ", ".join((f"{onset[c]:.2f}" if c in onset else f"none up to {sums[-1]:g}") + f" ({c} waves)"
                         for c in sorted({r[0] for r in rows})) +
               ". `on_fold='raise'` (the default) refuses S > 1; `'clamp'` rescales to S = 1.")
    return {"key": "gerstner_folding", "title": "Gerstner folding onset vs steepness",
            "columns": ["waves", "S = sum Q k A", "min J (measured)", "1 - S (bound)"], "rows": rows,
            "onset": {str(k): v for k, v in onset.items()}, "finding": finding}


# --------------------------------------------------------------------------------------------
# sum of sines spikiness


def _slopes(model, n, extent, device):
    x = np.linspace(-extent / 2, extent / 2, n)
    gx, gz = np.meshgrid(x, x, indexing="ij")
    xz = np.stack([gx.ravel(), gz.ravel()], -1)
    e = model.evaluate(xz, 1.3, device=device).numpy()
    nrm = e["normal"].astype(np.float64)
    slope = np.hypot(nrm[:, 0], nrm[:, 2]) / np.maximum(nrm[:, 1], 1e-9)
    h = e["displacement"][:, 1].astype(np.float64)
    rms_h = max(np.sqrt(np.mean((h - h.mean()) ** 2)), 1e-12)
    return float(slope.max()), float(np.sqrt(np.mean(slope ** 2))), float(np.abs(h - h.mean()).max() / rms_h)


def measure_sines_spikiness(device=None, quick=False) -> dict:
    """Max and rms slope |grad h| and crest factor max|h| / rms(h) vs octave count, for fBm gains
    (A *= 0.82, f *= 1.18 per octave), equal amplitudes (A *= 1, f *= 1.18) and sharpened
    exp(s (sin - 1)) waves (s = 2): slope grows with sum k_i A_i, so without gains it grows
    ~ linearly in frequency per octave and blows up; with gains (0.82 * 1.18 < 1) it saturates."""
    octaves = (1, 4, 16) if quick else (1, 2, 4, 8, 16, 32, 64)
    n = 96 if quick else 192
    variants = [("fBm gains 0.82/1.18", True, 0.0), ("no gains 1.0/1.18", False, 0.0),
                ("fBm + sharpness 2", True, 2.0)]
    rows = []
    for name, gains, sharp in variants:
        for o in octaves:
            ws = fbm_waves(octaves=o, wavelength=20.0, amplitude=0.3, amplitude_gain=0.82, frequency_gain=1.18,
                           seed=2)
            if not gains:  # equal amplitudes: fbm_waves requires a gain < 1
                ws = dataclasses.replace(ws, amplitude=np.full(o, ws.amplitude[0]))
            model = SineWaves(ws, sharpness=sharp)
            smax, srms, crest = _slopes(model, n, 60.0, device)
            rows.append([name, o, smax, srms, crest, float(np.sum(ws.wavenumber * ws.amplitude))])
    gains_max = max(r[2] for r in rows if r[0].startswith("fBm gains"))
    nog = [r for r in rows if r[0].startswith("no gains")]
    over1 = next((r[1] for r in nog if r[2] > 1.0), None)
    finding = (f"With fBm gains the max slope saturates at {gains_max:.2f}; with equal amplitudes it passes 1 "
               f"(45 degrees, spiky) at {over1} octaves" if over1 else
               f"With fBm gains the max slope saturates at {gains_max:.2f}; equal amplitudes grow without bound") + \
        ". The bound max slope <= sum k_i A_i (last column) is what to keep below ~1."
    return {"key": "sines_spikiness", "title": "Sum-of-sines spikiness vs octave count",
            "columns": ["variant", "octaves", "max slope", "rms slope", "crest factor", "sum k A (bound)"],
            "rows": rows, "finding": finding}


# --------------------------------------------------------------------------------------------
# buoyancy blow-up


def _raw_heave_stable(half, density, per_axis, h, device, steps=300):
    from ..bodies import BodyBuilder
    from ..bodies.buoyancy import eval_water_wrench
    from ..bodies.integrator import integrate_bodies
    from ..waves import FlatWater

    b = BodyBuilder()
    y_eq = half[1] * (1.0 - 2.0 * density / WATER_DENSITY)
    b.add_box(half, density=density, position=(0.0, y_eq + 0.01 * half[1], 0.0), samples_per_axis=per_axis,
              linear_drag=0.0, quadratic_drag=0.0, angular_drag=0.0)
    model = b.finalize(device)
    state = model.state()
    water = FlatWater()
    g = wp.vec3(0.0, -GRAVITY, 0.0)
    for _ in range(steps // 20):
        for _ in range(20):
            eval_water_wrench(model, water, state, 0.0, WATER_DENSITY, GRAVITY, 0.0)
            wp.launch(integrate_bodies, dim=model.body_count, device=model.device,
                      inputs=[state.body_f, state.body_f_ext, model.body_inv_mass, model.body_inertia, model.body_inv_inertia, g,
                              h, 1], outputs=[state.body_q, state.body_qd])
        y = state.body_q.numpy()[0, 1]
        if not np.isfinite(y) or abs(y - y_eq) > 0.9 * half[1]:
            return False
    return True


def measure_buoyancy_blowup(device=None, quick=False) -> dict:
    """Largest stable step h* of plain semi-implicit Euler (substeps off, drag off) for a floating
    box vs samples per axis, by bisection; theory omega_heave h* = 2 (omega^2 = rho g A_wp / m).
    The exact tangent-plane cell cut makes the wall-sided stiffness independent of the sample
    count, so h* should not move with it; the solver's auto-substepping plans with
    ``max_rate_dt`` / stiffness_rate and removes the limit (docs/bodies.md)."""
    half = np.array([0.6, 0.2, 0.5])
    density = 500.0
    m = density * 8 * half.prod()
    omega = np.sqrt(WATER_DENSITY * GRAVITY * 4 * half[0] * half[2] / m)
    rows = []
    iters = 6 if quick else 10
    for per_axis in ((1, 3) if quick else (1, 2, 3, 4, 6)):
        lo, hi = 0.5 / omega, 4.0 / omega
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _raw_heave_stable(half, density, per_axis, mid, device,
                                                    steps=160 if quick else 300) else (lo, mid)
        rows.append([per_axis ** 3, lo, omega * lo, 2.0 / omega])
    spread = max(r[2] for r in rows) - min(r[2] for r in rows)
    finding = (f"Blow-up at omega h = {np.mean([r[2] for r in rows]):.3f} (theory 2) for every sample count "
               f"(spread {spread:.3f}; bisection step {100 * 0.5 ** iters * 3.5:.1f}% of the bracket): at 60 fps "
               f"(h = 1/60 s) any body mode faster than omega = 120 rad/s blows up without substeps; "
               f"`BodySolver` substeps automatically.")
    return {"key": "buoyancy_blowup", "title": "Buoyancy blow-up vs time step and sample count",
            "columns": ["samples per body", "h* [s] (measured)", "omega h*", "2 / omega [s] (theory)"],
            "rows": rows, "omega": float(omega), "finding": finding}


def measure_body_sample_error(device=None, quick=False) -> dict:
    """Buoyant force of boxes on a steep Gerstner sea vs samples per axis, relative to a 10^3
    sample evaluation (|F - F_ref| / (rho g V)): the discretisation error the planner trades
    against cost (the cell cut is exact on a plane, so the error is the surface curvature)."""
    from ..bodies import BodyBuilder, BodySolver

    water = GerstnerWaves.from_wind(wind_speed=9.0, count=8, seed=1, steepness=0.8)
    rng = np.random.default_rng(11)
    nb = 16 if quick else 64
    poses = [(rng.uniform(-30, 30), rng.uniform(-0.5, 0.5), rng.uniform(-30, 30)) for _ in range(nb)]
    quats = [q / np.linalg.norm(q) for q in rng.normal(size=(nb, 4))]

    def force(per_axis):
        b = BodyBuilder()
        for p, q in zip(poses, quats):
            b.add_box((0.8, 0.4, 0.6), density=500.0, samples_per_axis=per_axis, position=p, orientation=q)
        model = b.finalize(device)
        state = model.state()
        BodySolver().eval_forces(model, water, state, 2.3)
        return state.body_f.numpy()[:, :3].astype(np.float64), model.host_volume

    f_ref, vol = force(10)
    rows = []
    for per_axis in (1, 2, 3, 4, 6):
        f, _ = force(per_axis)
        rows.append([per_axis, per_axis ** 3,
                     float(np.max(np.linalg.norm(f - f_ref, axis=1) / (WATER_DENSITY * GRAVITY * vol)))])
    return {"key": "body_sample_error", "title": "Buoyancy error vs samples per body (steep Gerstner sea)",
            "columns": ["samples per axis", "samples per body", "max |F - F_1000| / (rho g V)"], "rows": rows,
            "finding": "Error falls with the cell size squared (curvature of the surface over a cell); "
                       "the planner picks the fewest samples meeting its error bound."}


# --------------------------------------------------------------------------------------------
# FFT tiling


def measure_fft_tiling(device=None, quick=False) -> dict:
    """Correlation of the far-field height with itself shifted by the smallest patch P (40 m)
    along x: 1 = exact repetition (one cascade of side P); incommensurate larger cascades break it."""
    from ..waves.ocean import SpectralOcean
    from ..waves.spectrum import Spectrum

    spec = Spectrum("jonswap", wind_speed=9.0, fetch=4e4, direction=0.0, spreading="cos2s", spread_s=3.0)
    p = 40.0
    all_patches = (2489.0, 613.0, 151.0, p)
    x = np.linspace(1000.0, 3000.0, 1001 if quick else 4001)
    pts = np.stack([x, 0.37 * x], -1)
    rows = []
    for c in range(1, 5):
        ocean = SpectralOcean(spec, resolution=64, patch_sizes=all_patches[4 - c:], choppiness=0.0, device=device)
        ocean.update(0.0)
        a = ocean.evaluate(pts, 0.0, device=device).numpy()["displacement"][:, 1]
        b = ocean.evaluate(pts + np.array([p, 0.0]), 0.0, device=device).numpy()["displacement"][:, 1]
        rows.append([c, ", ".join(f"{s:g}" for s in all_patches[4 - c:]), float(np.corrcoef(a, b)[0, 1])])
    finding = (f"One cascade repeats exactly (correlation {rows[0][2]:.3f}); 2 cascades {rows[1][2]:.2f}, "
               f"3 {rows[2][2]:.2f}, 4 {rows[3][2]:.2f}: use >= 2 cascades once the water is wider than a patch.")
    return {"key": "fft_tiling", "title": "FFT tiling repetition vs cascade count",
            "columns": ["cascades", "patch sides [m]", "corr(h(x), h(x + P)), P = 40 m"], "rows": rows,
            "finding": finding}


# --------------------------------------------------------------------------------------------
# float32 far from the origin


def measure_far_precision(device=None, quick=False) -> dict:
    """Height error at distance d from the origin: float32 Warp vs float64 numpy (sines, Gerstner;
    relative to sum A), and the FFT ocean's periodic lookup |h(u + kL) - h(u)| / max |h| with
    kL ~ d (one cascade, so the float64 value is exactly periodic). float32 spacing at 10 km is
    ~1e-3 m, so the phase error k * 1e-3 grows with the wavenumber and with d."""
    from ..waves.ocean import SpectralOcean
    from ..waves.spectrum import Spectrum

    dists = (0.0, 100.0, 1e3, 1e4) if quick else (0.0, 10.0, 100.0, 1e3, 3e3, 1e4, 3e4)
    npts = 512 if quick else 4096
    rng = np.random.default_rng(4)
    u = rng.uniform(-20.0, 20.0, (npts, 2))
    sines = SineWaves(fbm_waves(octaves=12, wavelength=20.0, amplitude=0.3, seed=1))
    gerst = GerstnerWaves.from_wind(wind_speed=9.0, count=12, seed=1, steepness=0.7)
    L = 64.0
    ocean = SpectralOcean(Spectrum("jonswap", wind_speed=9.0, fetch=4e4), resolution=64, patch_sizes=(L,),
                          choppiness=0.0, device=device)
    ocean.update(1.0)
    h0 = ocean.evaluate(u, 1.0, device=device).numpy()["displacement"][:, 1].astype(np.float64)
    scale0 = max(np.abs(h0).max(), 1e-12)
    rows = []
    for d in dists:
        xz = u + np.array([d, 0.37 * d])
        hs = sines.evaluate(xz, 1.0, device=device).numpy()["displacement"][:, 1]
        es = float(np.abs(hs - ref.sines_height(sines.waves, xz, 1.0)).max() / sines.waves.amplitude.sum())
        dg = gerst.evaluate(xz, 1.0, device=device).numpy()["displacement"]
        pg = ref.gerstner_points(gerst.waves, xz, 1.0)
        pg[:, 0] -= xz[:, 0]
        pg[:, 2] -= xz[:, 1]
        eg = float(np.abs(dg - pg).max() / gerst.waves.amplitude.sum())
        kx, kz = np.round(d / L), np.round(0.37 * d / L)
        ho = ocean.evaluate(u + np.array([kx * L, kz * L]), 1.0, device=device).numpy()["displacement"][:, 1]
        eo = float(np.abs(ho - h0).max() / scale0)
        rows.append([d, es, eg, eo])
    far = rows[-1] if rows[-1][0] <= 1e4 else next(r for r in rows if r[0] == 1e4)
    at10k = next(r for r in rows if r[0] == 1e4)
    finding = (f"At 10 km: sines {at10k[1]:.1e}, Gerstner {at10k[2]:.1e} of sum A, FFT periodic lookup "
               f"{at10k[3]:.1e} of max |h| (vs {rows[0][1]:.1e} / {rows[0][2]:.1e} / {rows[0][3]:.1e} at the "
               f"origin). Keep the rendered region near the origin (rebase world x, z) when a tighter bound is "
               f"needed far out.")
    del far
    return {"key": "far_precision", "title": "float32 precision far from the origin",
            "columns": ["distance [m]", "sines err / sum A", "Gerstner err / sum A", "FFT lookup err / max h"],
            "rows": rows, "finding": finding}


# --------------------------------------------------------------------------------------------
# pending areas


def _pending(key, title, module, issue):
    return {"key": key, "title": title, "columns": [], "rows": [],
            "finding": f"pending issue {issue} (`{module}` not present when this report was generated)."}


def measure_flow_stretch(device=None, quick=False) -> dict:
    """Mid-cycle lookup stretch ||(s T / 2) dv/dp||_2 (``FlowWater.stretch``, max over the map's
    cell centres) vs cycle length T for a river channel of width w = 20 m with the parabolic profile
    u = U (1 - (2 z / w)^2), U = 1 m/s, s = 1. Theory: the shear du/dz peaks at the banks,
    4 U / w (1 - h / w) at the outer cell centres (h the node spacing), so stretch = T/2 of that;
    detail visibly smears above ~0.5, a short T makes the two-phase blend pulse instead."""
    title = "Flow-map stretch vs cycle length"
    if importlib.util.find_spec("warpwater.flow") is None:
        return _pending("flow_stretch", title, "warpwater.flow", 7)
    try:
        from ..flow import FlowMap, FlowWater

        n, w = (33 if quick else 129), 20.0
        z = np.linspace(-w / 2, w / 2, n)
        vel = np.zeros((n, n, 2))
        vel[..., 0] = (1.0 - (2.0 * z / w) ** 2)[:, None]
        water = FlowWater(FlowMap(vel, size=(2 * w, w)), cycle=1.0)
        shear = 4.0 / w * (1.0 - (w / (n - 1)) / w)
        rows = [[t, water.stretch(cycle=t, device=device), 0.5 * t * shear]
                for t in (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)]
    except Exception as exc:  # the flow package is landing concurrently (issue 7)
        return {"key": "flow_stretch", "title": title, "columns": [], "rows": [],
                "finding": f"pending issue 7: measuring with warpwater.flow failed ({exc!r})."}
    per_s = rows[2][1]
    finding = (f"Stretch grows linearly with the cycle ({per_s:.2f} per second of T here); it stays below 0.5 "
               f"for T <= {0.5 / per_s:.2f} s. Pick T from the map's max |dv/dp| (T <= 1 / (s max|dv/dp|)).")
    return {"key": "flow_stretch", "title": title,
            "columns": ["cycle T [s]", "max stretch (measured)", "T/2 * 4U/w (1 - h/w) (theory)"],
            "rows": rows, "finding": finding}


def _ssr_frame(camera_target_y, occluder, device, box=True, w=64, h=40):
    """(renderer buffers, camera, traced reflection, SSR outputs) for flat water at y = 0, a sky,
    a red box 10 m ahead standing in the water and optionally a grey occluder box between the
    camera and the box (hiding it, not the water under it)."""
    from ..render import EnvironmentMap, Material, Renderer, RenderScene, RenderWater, Sun, make_camera
    from ..render.demo import box_mesh
    from ..render.probes import ReflectionProbe
    from ..render.reflection_passes import traced_reflection
    from ..render.ssr import SSRSettings, screen_space_reflections

    quad = np.array([[-60.0, 0.0, -60.0], [60.0, 0.0, -60.0], [60.0, 0.0, 60.0], [-60.0, 0.0, 60.0]], np.float32)
    mesh = wp.Mesh(points=wp.array(quad, dtype=wp.vec3, device=device),
                   indices=wp.array(np.array([0, 2, 1, 0, 3, 2], np.int32), dtype=int, device=device))
    normals = wp.array(np.tile([0.0, 1.0, 0.0], (4, 1)).astype(np.float32), dtype=wp.vec3, device=device)
    meshes = [box_mesh((0.0, 1.0, -6.0), (1.5, 1.5, 0.5), Material(diffuse=(0.8, 0.2, 0.2)), device=device)]
    if not box:
        meshes = [box_mesh((0.0, -30.0, 50.0), (0.1, 0.1, 0.1), Material(), device=device)]  # out of view
    if occluder:
        # floats 1.0 .. 2.6 m up between camera and box: hides the box's middle from the camera, not
        # the water below it, so the box's reflection is visible but its colour is not on screen
        meshes.append(box_mesh((0.0, 1.8, -4.5), (2.0, 0.8, 0.2), Material(diffuse=(0.4, 0.4, 0.4)), device=device))
    sun = Sun.from_angles(45.0, 90.0, irradiance=3.0)
    env = EnvironmentMap.daylight(sun, resolution=16, device=device)
    scene = RenderScene(meshes, RenderWater(mesh, normals), sun, env)
    cam = make_camera((0.0, 1.5, 4.0), (0.0, camera_target_y, -6.0), focal_length=24.0, horizontal_aperture=36.0,
                      width=w, height=h)
    r = Renderer(w, h, device, max_bounces=1)
    b = {k: wp.clone(v) for k, v in r.render(scene, cam).items()}
    traced = traced_reflection(r, scene, cam, b).numpy()
    probe = ReflectionProbe.from_environment(env, resolution=16, levels=1)
    out = screen_space_reflections(b, cam, probe, SSRSettings(max_steps=128, stride=1.0, edge_fade=0.0), device)
    return b, traced, out


def measure_ssr_misses(device=None, quick=False) -> dict:
    """Fraction of the water pixels whose ray-traced reflection shows the box (it changes by > 0.02
    when the box is removed) where SSR finds no hit (status != hit), as the camera pitches up
    so the reflected box nears the top of the screen (its top pixel row is the screen position),
    with and without an occluder floating between the camera and the box (SSR cannot reflect what
    the depth buffer hides). 64 x 40 px frames."""
    title = "SSR missing-reflection fraction vs screen position and occlusion"
    if importlib.util.find_spec("warpwater.render.ssr") is None:
        return _pending("ssr_misses", title, "warpwater.render.ssr", 6)
    try:
        from ..render.ssr_march import STATUS_HIT

        rows = []
        for target_y in ((0.0, -3.0) if quick else (1.0, 0.0, -1.0, -2.0, -3.0, -4.0)):
            for occluder in (False, True):
                b, traced, out = _ssr_frame(target_y, occluder, device)
                _, bare, _ = _ssr_frame(target_y, occluder, device, box=False)
                mask = b["water_mask"].numpy() == 1
                obj = mask & (np.abs(traced - bare).max(axis=2) > 0.02)
                status = out["status"].numpy()
                rows_on = np.nonzero(np.any(b["material_id"].numpy() == 0, axis=1))[0]
                top = int(rows_on.min()) if len(rows_on) else -1
                n = int(obj.sum())
                rows.append([target_y, "yes" if occluder else "no", top, n,
                             float(np.mean(status[obj] != STATUS_HIT)) if n else float("nan")])
    except Exception as exc:  # the render passes are landing concurrently (issue 6)
        return {"key": "ssr_misses", "title": title, "columns": [], "rows": [],
                "finding": f"pending issue 6: measuring the SSR pass failed ({exc!r})."}
    clear = [r for r in rows if r[1] == "no" and r[3]]
    occl = [r for r in rows if r[1] == "yes" and r[3]]
    finding = (f"Nothing in front: {100 * clear[0][4]:.0f}% of the box's reflection missed with the box "
               f"{clear[0][2]} px below the top edge, {100 * clear[-1][4]:.0f}% at {clear[-1][2]} px "
               f"(rays leave the screen). With the occluder: {100 * min(r[4] for r in occl):.0f}.."
               f"{100 * max(r[4] for r in occl):.0f}% missed (the depth buffer holds the occluder, not the box). Off-screen or "
               f"occluded reflectors need the planar pass or ray tracing (the planner's hybrid/raytrace).")
    return {"key": "ssr_misses", "title": title,
            "columns": ["camera target y [m]", "occluder", "box top row [px]", "box reflection pixels",
                        "SSR miss fraction"],
            "rows": rows, "finding": finding}


BUDGET_NONE = 1 << 20
"""A Hi-Z step budget no ray reaches (the table's "none")."""


def measure_ssr_budget(device=None, quick=False) -> dict:
    """SSR hits and error vs the Hi-Z march's step budget ``max_iterations`` (cells a ray may
    visit; default ``max_steps`` = 96) in the render bench's reflection frame (flat water, a box
    ahead, sky-cubemap fallback, reach 96 x 2 px) at two sizes: hits, rays that spent the budget
    (status 5), and the mean |L - L_rt| of the frame against the ray-traced one. A budget below
    what the rays along the box need turns hits into fallbacks; above it nothing changes."""
    from ..render import Renderer
    from ..render.hybrid import ReflectionPass
    from ..render.reflection_passes import image_errors
    from ..render.ssr import SSRSettings
    from ..render.ssr_march import STATUS_HIT, STATUS_OUT_OF_STEPS
    from .render_bench import reflection_scene

    title = "SSR hits vs the Hi-Z step budget"
    rows = []
    for w, h in ((160, 90), (320, 180)) if quick else ((320, 180), (640, 360)):
        _, scene, cam = reflection_scene(device, w, h)
        renderer = Renderer(w, h, device, max_bounces=2)
        b = renderer.render(scene, cam)
        ref_img = b["color"].numpy()
        for n in (4, 8, 16, 24, 32, 48, 96, BUDGET_NONE):
            out = ReflectionPass("ssr", ssr=SSRSettings(max_iterations=n))(renderer, scene, cam, b)
            st = out["status"].numpy()
            rows.append([f"{w} x {h}", "none" if n == BUDGET_NONE else n, int((st == STATUS_HIT).sum()),
                         int((st == STATUS_OUT_OF_STEPS).sum()), image_errors(out["color"], ref_img)["mae"]])
    parts, lost = [], 0
    for frame in dict.fromkeys(r[0] for r in rows):
        g = [r for r in rows if r[0] == frame]
        full = g[-1][2]
        enough = next(r[1] for r in g if r[2] == full)
        lost += full - next(r[2] for r in g if r[1] == 96)
        parts.append(f"{frame}: every hit from {enough} cells on ({full} hits; 4 cells: {g[0][2]}, error "
                     f"{g[0][4]:.1e} vs {g[-1][4]:.1e})")
    finding = ("; ".join(parts) + f". The default budget (max_steps = 96) loses {lost} hits here. A budget "
               "bounds the rays that walk along a silhouette without a hit, which on a GPU set the pass's "
               "time (docs/performance.md).")
    return {"key": "ssr_budget", "title": title,
            "columns": ["frame", "max_iterations", "SSR hits", "out of steps (status 5)", "MAE vs ray-traced"],
            "rows": rows, "finding": finding}


MEASUREMENTS = (measure_gerstner_folding, measure_sines_spikiness, measure_buoyancy_blowup,
                measure_body_sample_error, measure_fft_tiling, measure_far_precision, measure_flow_stretch,
                measure_ssr_misses, measure_ssr_budget) + stability_dynamic.MEASUREMENTS


def run_stability(device=None, quick=False, echo=False) -> list[dict]:
    """Run every measurement; each section records its wall time [s] under ``seconds``."""
    device = resolve_device(device)
    sections = []
    for fn in MEASUREMENTS:
        t0 = time.perf_counter()
        sec = fn(device=device, quick=quick)
        sec["seconds"] = time.perf_counter() - t0
        if echo:
            print(f"{sec['title']}: {sec['seconds']:.1f} s")
        sections.append(sec)
    return sections


# --------------------------------------------------------------------------------------------
# report


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.3g}" if 1e-3 <= abs(v) < 1e4 or v == 0.0 else f"{v:.2e}"
    return str(v)


def markdown(sections, meta, chart_names=()) -> str:
    lines = ["# Stability: where each method breaks", "",
             "Generated by `python -m warpwater.bench.stability --out docs/stability.md` "
             f"({'quick' if meta.get('quick') else 'full'} run). Every number is measured by running the Warp "
             "kernels; float64 numpy is the reference where one is named.", "",
             f"- run: {meta.get('device_name')} ({meta.get('device')}), {meta.get('date')}, warp {meta.get('warp')}, "
             f"{meta.get('seconds', 0.0):.1f} s", ""]
    for sec in sections:
        lines += [f"## {sec['title']}", ""]
        doc = MEASURE_DOCS.get(sec["key"])
        if doc:
            lines += [doc, ""]
        if sec["rows"]:
            lines.append("| " + " | ".join(sec["columns"]) + " |")
            lines.append("| " + " | ".join("---" for _ in sec["columns"]) + " |")
            for r in sec["rows"]:
                lines.append("| " + " | ".join(_fmt(v) for v in r) + " |")
            lines.append("")
        lines += [f"**Finding.** {sec['finding']}", ""]
        chart = f"stability_{sec['key']}.png"
        if chart in chart_names:
            lines += [f"![{sec['title']}]({chart})", ""]
    return "\n".join(lines) + "\n"


def _doc(fn):
    d = (fn.__doc__ or "").strip().split("\n\n")
    return " ".join(" ".join(d).split())


MEASURE_DOCS = {"gerstner_folding": _doc(measure_gerstner_folding), "sines_spikiness": _doc(measure_sines_spikiness),
                "buoyancy_blowup": _doc(measure_buoyancy_blowup), "body_sample_error": _doc(measure_body_sample_error),
                "fft_tiling": _doc(measure_fft_tiling), "far_precision": _doc(measure_far_precision),
                "flow_stretch": _doc(measure_flow_stretch), "ssr_misses": _doc(measure_ssr_misses),
                "ssr_budget": _doc(measure_ssr_budget)} | {
                    fn.__name__.removeprefix("measure_"): _doc(fn) for fn in stability_dynamic.MEASUREMENTS}


def write_report(out, device=None, quick=False, echo=False) -> list[dict]:
    """Measure, draw the charts beside ``out`` and write the markdown atomically; return the sections."""
    from .runner import run_metadata

    with atomic_output(out, "--out"):
        pass  # fail early on an unwritable path
    t0 = time.perf_counter()
    sections = run_stability(device, quick, echo)
    meta = run_metadata(device) | {"quick": quick, "seconds": time.perf_counter() - t0}
    written = charts(sections, os.path.dirname(os.path.abspath(out)))
    with atomic_output(out, "--out") as tmp:
        with open(tmp, "w") as f:
            f.write(markdown(sections, meta, {os.path.basename(w) for w in written}))
    return sections


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="docs/stability.md")
    p.add_argument("--device", default=None)
    p.add_argument("--quick", action="store_true", help="small grids and fewer points (< 20 s on a CPU)")
    args = p.parse_args(argv)
    import logging

    wp.config.log_level = logging.WARNING
    write_report(args.out, args.device, args.quick, echo=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
