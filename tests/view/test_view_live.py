"""Live mode's simulation steps as ``simulate`` does, its controls change what it steps, and the
ray-traced image producer (CUDA-only on the page) renders on the CPU at a tiny size."""

import os

import numpy as np

import warpwater as ww
from warpwater.view.live import LiveSource
from warpwater.view.raytrace_panel import RayTracedView, camera_spec_from_view

from .conftest import ROOT

LAKE = os.path.join(ROOT, "usd_assets", "crates_lake.usda")


def test_live_steps_match_simulate(tmp_path):
    """Frame k of the live loop is frame k of the written stage (same kernels, same order)."""
    src = LiveSource.from_usd(LAKE, resolution=16, device="cpu")
    out = ww.simulate(ww.scene.with_overrides(ww.load_scene(LAKE), resolution=16), tmp_path / "s.usda", frames=4,
                      progress=False, device="cpu")
    from warpwater.io.usd_frames import read_water_frames
    from warpwater.io.usd_physics import read_body_frames

    ref = read_water_frames(out)
    tracks = [read_body_frames(out, b.prim_path)[1] for b in src.scene.bodies]
    for k in range(4):
        src.step()  # water at t_k, poses read at t_k, then bodies stepped to t_k+1
        fr = src.frame()
        # float32 points written to USD and read back: identical bits expected, 1e-6 m allows a text round trip
        np.testing.assert_allclose(fr.water[0][0].numpy(), ref.points[k], atol=1e-6)
        for i, pos in enumerate(tracks):
            np.testing.assert_allclose(fr.body_poses[i, :3], pos[k], atol=1e-5)  # usda writes ~7 digits


def test_live_controls_change_the_water_and_drop_a_crate():
    src = LiveSource.from_usd(LAKE, resolution=16, device="cpu")
    tun = {key: (i, v) for i, key, v in src.tunables()}
    assert set(tun) >= {"wind_speed", "steepness"}, tun
    src.step()
    before = src.frame().water[0][0].numpy().copy()
    src.set_attribute(0, "wind_speed", 2.0 * tun["wind_speed"][1])
    assert src.shown_t == src.t - src.dt  # the new surface is placed at the shown time
    after = src.surfaces[0].points.numpy()
    assert np.abs(after - before).max() > 0.05  # stronger wind: waves differ by centimetres at least
    n = len(src.bodies)
    view = src.drop_crate(src.drop_point())
    assert len(src.bodies) == n + 1 and view.name == "Dropped1"
    y0 = src.poses[-1, 1]
    for _ in range(6):
        src.step()
    assert src.poses[-1, 1] < y0 - 0.05  # it falls from 3 m above the water


def test_raytraced_image_on_cpu():
    scene = ww.scene.with_overrides(ww.load_scene(LAKE), resolution=16)
    rt = RayTracedView(scene, 16, 9, device="cpu")
    img = rt.image(0.0)
    assert img.shape == (9, 16, 3) and img.dtype == np.uint8 and img.std() > 1.0
    cam = scene.camera
    fov = 2 * np.arctan(0.5 * cam.vertical_aperture / cam.focal_length)
    same = camera_spec_from_view(cam.position, cam.target, cam.up, fov, 16 / 9, base=cam)
    assert abs(same.focal_length - cam.focal_length) < 1e-9 and abs(same.horizontal_aperture - 36.0) < 1e-9
    np.testing.assert_array_equal(rt.image(0.0, same), img)  # the browser's copy of the stage camera
    down = camera_spec_from_view(cam.position, (cam.position[0], cam.position[1] - 10, cam.position[2] + 1),
                                 (0, 1, 0), fov, 16 / 9, base=cam)
    assert np.abs(rt.image(0.0, down).astype(int) - img).mean() > 2.0  # looking down: water, no sky
