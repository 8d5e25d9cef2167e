"""Floating bodies appear in renders of a scene at their initial pose (demo.png shows them)."""

import dataclasses

import numpy as np

import warpwater as ww
from warpwater.render.scene_adapter import SceneRenderer
from warpwater.render.scene_scenery import body_mesh_at_rest


def test_body_mesh_is_closed_and_placed():
    spec = ww.BodySpec("box", density=500.0, half_extents=(0.5, 0.25, 0.4), position=(1.0, 2.0, 3.0),
                       orientation=(0.0, np.sin(0.3), 0.0, np.cos(0.3)))
    pts, faces, color = body_mesh_at_rest(spec)
    assert pts.shape == (8, 3) and faces.shape == (12, 3)
    np.testing.assert_allclose(pts.mean(axis=0), (1.0, 2.0, 3.0), atol=1e-12)
    vol = np.einsum("ij,ij->i", pts[faces[:, 0]] - pts.mean(0), np.cross(pts[faces[:, 1]] - pts.mean(0),
                                                                          pts[faces[:, 2]] - pts.mean(0))).sum() / 6
    assert abs(vol - 0.4) < 1e-12  # outward winding (positive volume); the rotation keeps it


def test_bodies_are_drawn():
    scene = ww.default_scene(resolution=9, ocean_resolution=64)
    bare = dataclasses.replace(scene, bodies=[])
    with_bodies = SceneRenderer(scene, 48, 27, "cpu").render(0.0)[1]
    without = SceneRenderer(bare, 48, 27, "cpu").render(0.0)[1]
    # scenery hits (material id >= 0) only where the crates, buoy and log are
    assert (with_bodies["material_id"].numpy() >= 0).sum() > 0
    assert (without["material_id"].numpy() >= 0).sum() == 0


def test_simulated_stage_bodies_follow_their_poses(tmp_path):
    """Rendering a simulated stage places each body at its time-sampled pose of that time."""
    from warpwater.render.scene_adapter import load_render_scene

    scene = ww.default_scene(resolution=9, ocean_resolution=64)
    path = ww.simulate(scene, tmp_path / "sim.usda", frames=6, progress=False)
    loaded, _ = load_render_scene(path)
    assert set(loaded.body_tracks) == {b.prim_path for b in loaded.bodies} and len(loaded.bodies) == 5
    r = SceneRenderer(loaded, 32, 18, "cpu")
    bodies = r.scenery[len(loaded.meshes):]
    for frame in (0, 5):
        r.update(frame / loaded.fps)
        for body, s in zip(loaded.bodies, bodies):
            times, pos, ori = loaded.body_tracks[body.prim_path]
            centre = s.scene_mesh.mesh.points.numpy().astype(np.float64).mean(axis=0)
            local_mean = body.triangle_mesh()[0].mean(axis=0)
            from warpwater.render.scene_scenery import _quat_matrices

            expected = _quat_matrices(ori[frame:frame + 1])[0] @ local_mean + pos[frame]
            np.testing.assert_allclose(centre, expected, atol=1e-4)
