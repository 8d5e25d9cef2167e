"""WaterSurface: grid displacement matches the model, the BVH is refitted (not rebuilt) and hit
where the displaced surface is, authored meshes with a transform are displaced in world space."""

import numpy as np
import pytest
import warp as wp

from warpwater.bench import reference as ref
from warpwater import WarpwaterError
from warpwater.surface import WaterSurface
from warpwater.waves import GerstnerWaves, SineWaves, WaveSet


def gerstner(rng, n=4, steep=0.6):
    ws = WaveSet(wavelength=rng.uniform(5, 30, n), amplitude=rng.uniform(0.05, 0.3, n),
                 direction=rng.uniform(0, 360, n), phase=rng.uniform(0, 6.28, n))
    ws.steepness = steep / n / (ws.wavenumber * ws.amplitude)
    return GerstnerWaves(ws)


def test_grid_matches_reference(device, rng):
    model = gerstner(rng)
    surf = WaterSurface(model, size=(40.0, 30.0), resolution=(17, 13), center=(5.0, -2.0), device=device)
    t = rng.uniform(0, 20)
    surf.update(t)
    rest = surf.rest.numpy()
    assert rest[:, 0].min() == pytest.approx(-15.0) and rest[:, 2].max() == pytest.approx(13.0)
    p_ref = ref.gerstner_points(model.waves, rest[:, [0, 2]].astype(np.float64), t)
    np.testing.assert_allclose(surf.points.numpy(), p_ref, atol=1e-4)
    faces = surf.faces_numpy()
    assert faces.shape == (16 * 12 * 2, 3) and faces.max() == 17 * 13 - 1
    # winding: every face normal points up and agrees in orientation with the analytic vertex
    # normals (the 2.5 m grid under-samples 5 m waves, so they differ by discretisation, not sign)
    p = surf.points.numpy()
    fn = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    vn = surf.normals.numpy()[faces].mean(axis=1)
    assert np.all(fn[:, 1] > 0) and np.all(np.einsum("ij,ij->i", fn, vn) > 0.8)
    uv = surf.uvs.numpy()
    assert uv.min() == 0.0 and uv.max() == 1.0


@wp.kernel
def cast_down(mesh: wp.uint64, xz: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    i = wp.tid()
    q = wp.mesh_query_ray(mesh, wp.vec3(xz[i][0], 50.0, xz[i][1]), wp.vec3(0.0, -1.0, 0.0), 1.0e4)
    out[i] = 50.0 - q.t if q.result else -1.0e9


def test_refit_not_rebuild(device, rng):
    waves = WaveSet(wavelength=[20.0], amplitude=[1.0], direction=[0.0])
    surf = WaterSurface(SineWaves(waves), size=(40.0, 40.0), resolution=(81, 9), device=device)
    surf.update(0.0)
    mesh_id = surf.mesh.id
    xz = wp.array(np.array([[2.5, 0.0], [-7.5, 3.0]], dtype=np.float32), dtype=wp.vec2, device=device)
    out = wp.zeros(2, dtype=float, device=device)
    for t in (0.0, 1.7):
        surf.update(t)
        assert surf.mesh.id == mesh_id
        wp.launch(cast_down, 2, inputs=[surf.mesh.id, xz], outputs=[out], device=device)
        h = np.sin(2 * np.pi / 20 * xz.numpy()[:, 0] - waves.angular_frequency[0] * t)
        # piecewise-linear mesh with 0.5 m spacing: chord error <= (k dx)^2 / 8 * A ~ 1.2e-3
        np.testing.assert_allclose(out.numpy(), h, atol=2e-3)


def test_authored_mesh_with_transform(device, rng):
    """An authored mesh under a translation + rotation about Y is displaced at its world (x, z)."""
    model = gerstner(rng, 3, 0.5)
    rest = np.array([[0, 0, 0], [4, 0, 0], [0, 0, 4], [4, 0, 4]], dtype=np.float64) + rng.uniform(-2, 2, (4, 3))
    faces = np.array([[0, 2, 1], [1, 2, 3]])
    a = rng.uniform(0, 2 * np.pi)
    m = np.eye(4)
    m[:3, :3] = [[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]]  # row-vector rotation
    m[3, :3] = rng.uniform(-10, 10, 3)
    surf = WaterSurface(model, rest_points=rest, faces=faces, local_to_world=m, device=device).update(3.0)
    world_rest = rest @ m[:3, :3] + m[3, :3]
    disp = ref.gerstner_points(model.waves, world_rest[:, [0, 2]], 3.0)
    disp[:, 0] -= world_rest[:, 0]
    disp[:, 2] -= world_rest[:, 2]
    world = world_rest + disp
    local = (world - m[3, :3]) @ np.linalg.inv(m[:3, :3])
    np.testing.assert_allclose(surf.points.numpy(), local, atol=2e-4)


def test_static_surface(device):
    rest = np.array([[0, 1, 0], [1, 1, 0], [0, 1, 1]], dtype=float)
    surf = WaterSurface(None, rest_points=rest, faces=[[0, 2, 1]], device=device).update(5.0)
    np.testing.assert_array_equal(surf.points.numpy(), rest.astype(np.float32))
    with pytest.raises(WarpwaterError, match="rest_points"):
        WaterSurface(None)


@pytest.mark.parametrize("kw,match", [
    ({"size": (0.0, 10.0)}, "size"), ({"size": (np.nan, 10.0)}, "size"), ({"resolution": (1, 10)}, r"resolution\[0\]"),
    ({"resolution": (10, -3)}, r"resolution\[1\]"), ({"rest_points": np.zeros((4, 3)), "faces": [[0, 1, 9]]}, "faces"),
])
def test_surface_bad_input(kw, match):
    model = SineWaves(WaveSet(wavelength=[10.0], amplitude=[0.1], direction=[0.0]))
    with pytest.raises(WarpwaterError, match=match):
        WaterSurface(model, **kw)


def test_too_large_grid_is_refused_before_allocating(monkeypatch, rng):
    """An 8192^2 grid needs ~14 GB (56 B a vertex, 76 B a triangle with its BVH): with 1 GB free it
    is refused, naming ``resolution``, before any device array exists; so is a large authored mesh."""
    import warpwater.core as core
    import warpwater.surface.surface as surface_mod

    model = SineWaves.fbm(octaves=2)
    monkeypatch.setattr(core, "_available_bytes", lambda device=None: 10**9)

    def no_alloc(*args, **kwargs):
        raise AssertionError("allocated before the memory check")

    with monkeypatch.context() as m:
        m.setattr(surface_mod.wp, "empty", no_alloc)
        m.setattr(surface_mod.wp, "array", no_alloc)
        with pytest.raises(WarpwaterError, match=r"resolution: needs about 1[0-9]\.\d GB .*8192 x 8192"):
            WaterSurface(model, resolution=(8192, 8192), device="cpu")
        m.setattr(core, "_available_bytes", lambda device=None: 10**8)  # 1M vertices, 2M triangles: 208 MB
        faces = rng.integers(0, 3, (2_000_000, 3))
        with pytest.raises(WarpwaterError, match=r"rest_points: needs about 208\.0 MB"):
            WaterSurface(model, rest_points=rng.uniform(-1, 1, (1_000_000, 3)), faces=faces, device="cpu")
    # a grid that fits goes ahead, and the estimate covers every array the surface holds
    surf = WaterSurface(model, resolution=(65, 33), device="cpu").update(0.0)
    arrays = sum(a.capacity for a in (surf.rest, surf.uvs, surf.indices, surf.points, surf.velocities, surf.normals))
    estimate = surface_mod.surface_bytes(surf.vertex_count, surf.face_count)
    assert arrays <= estimate <= arrays + surface_mod.FACE_BYTES * surf.face_count
