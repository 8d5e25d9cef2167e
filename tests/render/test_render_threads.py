"""The renderer's banded CPU launches (warpwater.render.bands) equal the one-thread frame bit for bit.

A small waved-ocean scene with a floor, a box, sun and scattering water is drawn with one and
with two CPU threads; every buffer and every screen-space pass's output must be equal
(np.array_equal). ``MIN_BAND_ELEMENTS`` is lowered so that these small launches really split,
and a spy on :func:`warpwater.cpu_threads.bands` asserts each kernel ran in two bands.
"""

import numpy as np
import pytest

from warpwater import cpu_threads
from warpwater.bench.render_bench import REFLECTION_CAMERA, _ocean
from warpwater.render import EnvironmentMap, Material, Renderer, RenderScene, RenderWater, SceneMesh, Sun, make_camera
from warpwater.render.demo import box_mesh

from render_helpers import horizontal_quad

W, H = 40, 24


BAND_SPY_MIN_ELEMENTS = 16
"""Launches of more elements than this split (the band_spy fixture of tests/conftest.py)."""


def _scene(volume_scattering=True):
    surf = _ocean("cpu", 17)
    water = RenderWater(surf.mesh, surf.normals, model=surf.model, rest=surf.rest, absorption=(0.3, 0.08, 0.05),
                        scattering=(0.05, 0.08, 0.1) if volume_scattering else (0.0, 0.0, 0.0), phase_g=0.6)
    floor = SceneMesh(horizontal_quad(-2.0, half=60.0, device="cpu"), Material(diffuse=(0.6, 0.55, 0.4)))
    box = box_mesh((0.0, 0.5, 12.0), (2.5, 2.0, 1.0), Material(diffuse=(0.7, 0.3, 0.15)), device="cpu")
    sun = Sun.from_angles(40.0, -115.0, irradiance=3.0)
    return RenderScene([floor, box], water, sun, EnvironmentMap.constant((0.4, 0.5, 0.7), sun=sun, device="cpu"))


def _camera():
    return make_camera(REFLECTION_CAMERA["position"], REFLECTION_CAMERA["target"],
                       focal_length=REFLECTION_CAMERA["focal_length"],
                       horizontal_aperture=REFLECTION_CAMERA["horizontal_aperture"], width=W, height=H)


def _frame(threads, volume):
    """Every buffer of one megakernel frame, plus each screen-space pass's output, as numpy."""
    from warpwater.render.caustics import CausticsMap, CausticsTexture
    from warpwater.render.hybrid import REFLECTION_TECHNIQUES, ReflectionPass
    from warpwater.render.reflection_passes import traced_reflection
    from warpwater.render.refraction_ss import ScreenSpaceRefraction

    cpu_threads.set_cpu_threads(threads)
    scene, cam = _scene(), _camera()
    r = Renderer(W, H, "cpu", max_bounces=2, volume=volume, volume_steps=8, volume_resolution=2,
                 shaft_map_resolution=16, wave_normals=True)
    b = r.render(scene, cam)
    out = {f"buffer {k}": v.numpy().copy() for k, v in b.items()}
    if volume != "traced":
        return out
    for tech in REFLECTION_TECHNIQUES[1:]:
        res = ReflectionPass(tech)(r, scene, cam, b)
        out[f"refl {tech}"] = res["color"].numpy()
    out["traced reflection"] = traced_reflection(r, scene, cam, b).numpy()
    out["ss refraction"] = ScreenSpaceRefraction().apply(r, scene, cam, b, b["color"]).numpy()
    cm = CausticsMap((-10.0, -2.0), (20.0, 20.0), resolution=16, rays=32, floor_depth=2.0, device="cpu")
    out["caustics map"] = cm.apply(r, scene, cam, b, b["color"]).numpy()
    out["caustics texture"] = CausticsTexture(device="cpu").apply(r, scene, cam, b, b["color"]).numpy()
    return out


@pytest.mark.parametrize("volume", ["traced", "shafts"])
def test_two_threads_draw_the_one_thread_frame(band_spy, volume):
    one = _frame(1, volume)
    assert not band_spy  # one thread: no launch is split
    two = _frame(2, volume)
    assert one.keys() == two.keys()
    for k in one:
        assert np.array_equal(one[k], two[k]), k
    assert np.any(one["buffer color"] > 0) and np.any(one["buffer water_mask"] > 0)
    split = {k for k, n in band_spy.items() if n == 2}
    expect = ["render_buffers", "render_color", "volume_prepass"]
    if volume == "shafts":
        expect.append("build_shaft_map")
    else:
        expect += ["ssr_kernel", "planar_render_kernel", "planar_lookup_kernel", "probe_reflection_kernel",
                   "traced_reflection_kernel", "composite_kernel", "ss_refraction_kernel",
                   "traced_refraction_kernel", "composite_refraction_kernel", "caustics_shade",
                   "texture_caustics_shade", "blend_map", "splat_caustics"]
    for name in expect:
        assert any(name in k for k in split), (name, sorted(band_spy))


def test_caustics_in_ray_order_equal_the_atomic_splat():
    """The CPU's per-ray slots summed in ray order (add_ray_flux) against the atomic splat on one
    CPU thread: the same flux map and flux_in, bit for bit."""
    import warp as wp

    from warpwater.render.caustics import CausticsMap, splat_caustics

    scene = _scene(volume_scattering=False)
    r = Renderer(W, H, "cpu")
    cm = CausticsMap((-10.0, -2.0), (20.0, 20.0), resolution=16, rays=48, floor_depth=2.0, device="cpu")
    cpu_threads.set_cpu_threads(2)
    try:
        cm.update(r, scene)
    finally:
        cpu_threads.set_cpu_threads(None)
    args, _area, n = cm._args(scene, scene.water.ior)
    args.seed = 0
    assert n[0] > 48 and n[1] > 48  # the emission margin's extra rays are in both paths
    flux = wp.zeros((16, 16), dtype=wp.vec3, device="cpu")
    flux_in = wp.zeros(1, dtype=wp.vec3, device="cpu")
    wp.launch(splat_caustics, dim=(n[1], n[0]), device="cpu",
              inputs=[scene.device_args("cpu"), r.options, args, wp.vec2i(*n), 0, flux, flux_in, None, None, 0])
    assert np.array_equal(cm.flux_map.numpy(), flux.numpy())
    assert np.array_equal(cm._flux_in.numpy(), flux_in.numpy())
    assert np.count_nonzero(flux.numpy()) > 10
