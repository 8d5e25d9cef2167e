"""The reflection / screen-space refraction rows' ground truth (render_bench.gt_reflection_scene:
the reflection scene lit by the sky alone, surfaces emitting, water a pure absorber) against
Mitsuba's volpath; skipped without mitsuba."""

import importlib.util
import math

import numpy as np
import pytest

from warpwater.bench import render_bench as rb
from warpwater.render import Renderer

W, H = 64, 36


def _supersampled(scene_fn, k):
    """The max_bounces = 2 ray-traced frame at k x k rays per pixel (box filter, as Mitsuba's)."""
    scene, cam = scene_fn(W * k, H * k)
    img = Renderer(W * k, H * k, "cpu", max_bounces=2).render(scene, cam)["color"].numpy().astype(np.float64)
    return img.reshape(H, k, W, k, 3).mean(axis=(1, 3))


def test_raytraced_sky_lit_reflection_vs_mitsuba(rng):
    """The variant's light paths meet the flat water once (reflect or refract, then an emitter or
    the sky), all traced by both renderers, so the ray-traced frame is exact up to pixel
    aliasing: with k x k rays per pixel an edge pixel is off by ~c / k, so L_8 - L_4 ~ c / 8 ~ the
    error of L_8, and |L_8 - L_mitsuba| <= 2 gt_error(L_4, L_8) + 2 noise (noise: Mitsuba's floor
    E |m - L|, 2 x 1024 spp; factors 2 as margins). One ray per pixel (the bench's frame) must
    be worse than that bound: its aliasing is what error_gt_raytraced measures. Sky and
    absorption random (sky 0.05-0.3 per channel, sigma_a = SIGMA x 0.5-2)."""
    pytest.importorskip("mitsuba")
    sky = tuple(float(c) for c in rng.uniform(0.05, 0.3, 3))
    sigma = tuple(float(s) for s in np.asarray(rb.SIGMA) * rng.uniform(0.5, 2.0, 3))

    def scene_fn(w, h):
        return rb.gt_reflection_scene("cpu", w, h, sky=sky, absorption=sigma)[1:]

    scene, cam = scene_fn(W, H)
    b = Renderer(W, H, "cpu", max_bounces=2).render(scene, cam)
    mask = b["water_mask"].numpy() != 0
    m, noise = rb.mitsuba_ground_truth(scene, cam, 2048, mask, seed=int(rng.integers(1 << 20)))
    l4, l8 = _supersampled(scene_fn, 4), _supersampled(scene_fn, 8)
    tol = 2.0 * rb.gt_error(l4, l8, mask) + 2.0 * noise
    err8 = rb.gt_error(l8, m, mask)
    err1 = rb.gt_error(b["color"].numpy().astype(np.float64), m, mask)
    assert err8 < tol, (err8, tol, noise, sky, sigma)
    assert err1 > tol, (err1, tol)


def test_reflection_rows_carry_error_gt():
    """refl_* and refr_screen rows carry a finite error_gt with Mitsuba's noise floor and the
    ray-traced frame's own distance. The caustics row's error_gt is the floor map against Mitsuba's light
    tracer (its own metric), within 2 %: measured 0.95 % with a 0.87 % noise floor. Mitsuba's 1024 spp
    resolve every error: error_gt > 2 x noise floor (measured at 32 x 18: noise 0.5 %, errors
    4-7 %, pixel aliasing of the one-ray-per-pixel frames dominating at this size)."""
    mitsuba = importlib.util.find_spec("mitsuba") is not None
    rows = {r["case"]: r for r in rb.reflection_rows("cpu", 32, 18, 1, ground_truth=True)}
    keys = ("refl_ssr", "refl_planar", "refl_cubemap", "refl_hybrid", "refr_screen")
    if not mitsuba:
        assert all(rows[k]["error_gt"] is None and "mitsuba" in rows[k]["error_gt_note"] for k in keys)
        pytest.skip("mitsuba not installed: error_gt not measured")
    for k in keys:
        r = rows[k]
        assert r["error_gt_metric"] == rb.GT_METRIC and math.isfinite(r["error_gt"]) and r["error_gt"] > 0.0
        assert 0.0 < r["error_gt_noise"] < 0.05 and math.isfinite(r["error_gt_raytraced"])
        assert r["error_gt"] > 2.0 * r["error_gt_noise"] and r["error_gt_raytraced"] > 2.0 * r["error_gt_noise"], r
    from warpwater.bench.caustics_reference import GT_METRIC as CAUSTICS_METRIC

    c = rows["caustics_raytrace"]
    assert c["error_gt_metric"] == CAUSTICS_METRIC and math.isfinite(c["error_gt"]), c
    # flat-water flux conservation over the grown emission area: float32 atomic sums of ~1.7e4 rays,
    # worst case N eps32 = 2e-3
    assert c["error"] < 2e-3, c
    assert 0.0 < c["error_gt_noise"] < 0.03 and c["error_gt"] < 0.02 + 2.0 * c["error_gt_noise"], c
