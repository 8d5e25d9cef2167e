"""The colour pass's two schedules (one thread per pixel vs one launch per path-tree level) give
the same image; a full wavefront queue falls back to the leaf estimate and is counted."""

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError
from warpwater.render import EnvironmentMap, Material, Renderer, RenderScene, Sun, make_camera
from warpwater.render import raytrace
from warpwater.render.demo import RippleWater, box_mesh, checkerboard_floor


def _scene(device, foam):
    water = RippleWater((10.0, 10.0), (40, 40), ripples=((0.08, 1.5, 0.3, 0.0), (0.05, 0.7, 2.0, 1.0)),
                        device=device, roughness=0.05)
    if foam:
        n = water.body.mesh.points.shape[0]
        phi = np.clip(np.random.default_rng(3).uniform(-0.5, 1.0, n), 0.0, 1.0).astype(np.float32)
        water.body.foam = wp.array(phi, dtype=float, device=device)
    floor = checkerboard_floor((10.0, 10.0), (5, 5), -1.0, device=device)
    box = box_mesh((0.5, 0.0, -1.0), (0.3, 0.8, 0.3), Material(diffuse=(0.7, 0.3, 0.1)), device=device)
    sun = Sun.from_angles(40.0, -70.0)
    return RenderScene([floor, box], water.body, sun, EnvironmentMap.daylight(sun, resolution=16, device=device))


CAMERAS = [((0.0, 1.2, 3.0), (0.0, -0.5, -2.0)),   # above, floor seen through the water
           ((0.0, -0.5, 2.0), (0.0, 0.6, -2.0)),   # under water looking up (total internal reflection)
           ((0.0, 0.03, 3.0), (0.0, 0.03, -2.0))]  # grazing, among the ripples


@pytest.mark.parametrize("bounces", [0, 1, 3])
def test_wavefront_equals_megakernel(device, bounces):
    """Same path tree and device functions: equal up to float32 summation order (1e-5 relative)."""
    w, h = 24, 16
    scene = _scene(device, foam=bounces == 1)
    mk = Renderer(w, h, device, max_bounces=bounces, schedule="megakernel")
    wf = Renderer(w, h, device, max_bounces=bounces, schedule="wavefront")
    for pos, target in CAMERAS:
        cam = make_camera(pos, target, width=w, height=h)
        a = mk.render(scene, cam, buffers=False)["color"].numpy().astype(np.float64)
        b = wf.render(scene, cam, buffers=False)["color"].numpy().astype(np.float64)
        assert a.max() > 0.0
        np.testing.assert_allclose(b, a, rtol=1e-5, atol=1e-5 * a.mean())
        assert wf.queue_overflow() == 0


def test_full_queue_gets_the_leaf_estimate(device, monkeypatch):
    """With one queue slot only one child ray is traced: every other pixel is the max_bounces = 0
    image (children estimated from the environment / in-scatter colour), and the rest is counted."""
    monkeypatch.setattr(raytrace, "WAVEFRONT_QUEUE_FACTOR", 1e-9)
    w, h = 20, 12
    scene = _scene(device, foam=False)
    cam = make_camera(*CAMERAS[0], width=w, height=h)
    wf = Renderer(w, h, device, max_bounces=1, schedule="wavefront")
    out = wf.render(scene, cam)
    img = out["color"].numpy()
    leaf = Renderer(w, h, device, max_bounces=0, schedule="megakernel").render(scene, cam)["color"].numpy()
    water = int(out["water_mask"].numpy().sum())
    assert water > 100
    differ = np.any(np.abs(img - leaf) > 1e-5 * leaf.mean(), axis=2)
    assert np.count_nonzero(differ) <= 1
    assert wf.queue_overflow() >= 2 * water - 1  # a water pixel seen from above has two children


def test_schedule_choice(device):
    r = Renderer(8, 8, device)
    assert r.schedule == ("wavefront" if wp.get_device(device).is_cuda else "megakernel")
    assert Renderer(8, 8, device, schedule="wavefront").schedule == "wavefront"
    assert r.queue_overflow() == 0
    with pytest.raises(WarpwaterError, match="schedule"):
        Renderer(8, 8, device, schedule="fastest")
