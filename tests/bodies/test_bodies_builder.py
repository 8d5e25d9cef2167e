"""BodyBuilder -> BodyModel: mass properties, buoyancy samples, input validation.

References are float64: closed-form box/sphere inertia, and for the capsule an independent
1-D quadrature over its radius profile rho(y) (solid of revolution about Y):
V = int pi rho^2 dy, I_yy = int pi rho^4 / 2 dy, I_xx = int (pi rho^4 / 4 + pi rho^2 y^2) dy.
Model arrays are float32, so exact quantities are compared at rel 2e-6 (a few float32 ulps).
"""

import numpy as np
import pytest
from scipy import integrate

from warpwater import WarpwaterError
from warpwater.bodies import BodyBuilder, BodySolver
from warpwater.waves.flat import FlatWater

F32 = 2e-6  # relative tolerance for float64 values stored as float32


def _sample_moment(model, b, density):
    """Second moment of body b's samples, sum rho V_i (|r|^2 I - r r^T) [kg m^2] (float64)."""
    start = model.body_sample_start.numpy()
    sl = slice(start[b], start[b + 1])
    r = model.sample_point.numpy()[sl].astype(np.float64)
    v = model.sample_volume.numpy()[sl].astype(np.float64)
    return density * (np.einsum("i,ij->", v, r * r) * np.eye(3) - np.einsum("i,ij,ik->jk", v, r, r)), r, v


def test_box_mass_inertia_and_exact_cells(device, rng):
    he = rng.uniform(0.1, 1.5, 3)
    density = rng.uniform(100.0, 2000.0)
    counts = tuple(int(n) for n in rng.integers(1, 7, 3))
    b = BodyBuilder()
    i = b.add_box(he, density=density, samples_per_axis=counts)
    model = b.finalize(device)
    assert i == 0 and model.body_count == 1 and model.sample_count == int(np.prod(counts))
    vol = 8 * np.prod(he)
    m = density * vol
    inertia = m / 3 * np.diag([he[1] ** 2 + he[2] ** 2, he[0] ** 2 + he[2] ** 2, he[0] ** 2 + he[1] ** 2])
    np.testing.assert_allclose(model.body_mass.numpy()[0], m, rtol=F32)
    np.testing.assert_allclose(model.body_inv_mass.numpy()[0], 1 / m, rtol=F32)
    np.testing.assert_allclose(model.body_inertia.numpy()[0], inertia, rtol=F32, atol=F32 * inertia.max())
    np.testing.assert_allclose(model.body_inv_inertia.numpy()[0] @ inertia, np.eye(3), atol=1e-5)
    cell = 2 * he / np.array(counts)
    np.testing.assert_allclose(model.body_cell_size.numpy()[0], cell, rtol=F32)
    # exact cells: equal volumes; second moment of the cell centres = I minus each cell's own inertia
    moment, r, v = _sample_moment(model, 0, density)
    np.testing.assert_allclose(v, vol / np.prod(counts), rtol=F32)
    own = m / 12 * np.diag([cell[1] ** 2 + cell[2] ** 2, cell[0] ** 2 + cell[2] ** 2, cell[0] ** 2 + cell[1] ** 2])
    np.testing.assert_allclose(moment + own, inertia, rtol=1e-5, atol=1e-5 * inertia.max())
    np.testing.assert_allclose(np.abs(r).max(axis=0), he - cell / 2, rtol=1e-5)


def test_mass_or_density_give_the_same_body(device, rng):
    r = rng.uniform(0.2, 1.0)
    mass = rng.uniform(1.0, 500.0)
    b = BodyBuilder()
    b.add_sphere(r, mass=mass, samples_per_axis=3)
    b.add_sphere(r, density=mass / (4 / 3 * np.pi * r**3), samples_per_axis=3)
    model = b.finalize(device)
    np.testing.assert_allclose(model.body_mass.numpy(), [mass, mass], rtol=F32)
    i0, i1 = model.body_inertia.numpy()
    np.testing.assert_allclose(i0, 0.4 * mass * r * r * np.eye(3), rtol=F32, atol=1e-9)
    np.testing.assert_allclose(i0, i1, rtol=F32)


def _capsule_reference(r, h):
    def rho(y):
        return r if abs(y) <= h else np.sqrt(max(r * r - (abs(y) - h) ** 2, 0.0))
    pts = [-h, h]
    vol = integrate.quad(lambda y: np.pi * rho(y) ** 2, -h - r, h + r, points=pts)[0]
    iyy = integrate.quad(lambda y: np.pi * rho(y) ** 4 / 2, -h - r, h + r, points=pts)[0]
    ixx = integrate.quad(lambda y: np.pi * rho(y) ** 4 / 4 + np.pi * rho(y) ** 2 * y * y, -h - r, h + r,
                         points=pts)[0]
    return vol, np.diag([ixx, iyy, ixx])


def test_sphere_and_capsule_samples(device, rng):
    """Sample volumes sum to the exact volume, centroid at the centre of mass, and their second
    moment approaches the inertia: the point samples miss each cell's own inertia, m c^2 / 6
    = 1.2% of a sphere's at 12 cells across (measured: sphere -1.1%, capsule -0.3..-1.2%), so 3%."""
    r, h = rng.uniform(0.2, 1.0), rng.uniform(0.1, 1.5)
    density = rng.uniform(200.0, 1500.0)
    b = BodyBuilder()
    b.add_sphere(r, density=density, samples_per_axis=12)
    b.add_capsule(r, h, density=density, sample_count=3000)
    model = b.finalize(device)
    vol_c, unit_i_c = _capsule_reference(r, h)
    np.testing.assert_allclose(model.body_volume.numpy(), [4 / 3 * np.pi * r**3, vol_c], rtol=F32)
    np.testing.assert_allclose(model.body_inertia.numpy()[1], density * unit_i_c, rtol=1e-5,
                               atol=1e-9 * density)
    for k, exact in enumerate([0.4 * density * 4 / 3 * np.pi * r**5 * np.eye(3), density * unit_i_c]):
        moment, pts, v = _sample_moment(model, k, density)
        np.testing.assert_allclose(v.sum(), model.body_volume.numpy()[k], rtol=1e-5)
        np.testing.assert_allclose((pts * v[:, None]).sum(0) / v.sum(), 0.0, atol=1e-6 * r)
        np.testing.assert_allclose(np.diag(moment), np.diag(exact), rtol=0.03)


def test_mesh_box_matches_add_box(device, rng):
    trimesh = pytest.importorskip("trimesh")
    he = rng.uniform(0.2, 1.0, 3)
    offset = rng.uniform(-2, 2, 3)
    density = rng.uniform(200, 900)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    mesh = trimesh.creation.box(extents=2 * he)
    mesh.apply_translation(offset)  # mesh origin is not its centre of mass
    pos = rng.uniform(-3, 3, 3)
    b = BodyBuilder()
    b.add_mesh(mesh.vertices, mesh.faces, density=density, position=pos, orientation=q, samples_per_axis=5)
    b.add_box(he, density=density, samples_per_axis=5)
    model = b.finalize(device)
    np.testing.assert_allclose(model.body_mass.numpy()[0], model.body_mass.numpy()[1], rtol=1e-5)
    np.testing.assert_allclose(model.body_inertia.numpy()[0], model.body_inertia.numpy()[1], rtol=1e-5,
                               atol=1e-6 * model.body_inertia.numpy()[1].max())
    np.testing.assert_allclose(model.body_com_offset[0], offset, atol=1e-9)
    # body frame origin = centre of mass = position + R offset
    x, y, z, w = q
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(model.body_q.numpy()[0, :3], pos + rot @ offset, atol=1e-5)
    # every grid cell of an axis-aligned box mesh is inside: same samples as add_box
    start = model.body_sample_start.numpy()
    p = model.sample_point.numpy()
    a, c = p[start[0]:start[1]], p[start[1]:start[2]]
    order = lambda s: s[np.lexsort(np.round(s, 5).T)]  # noqa: E731
    np.testing.assert_allclose(order(a), order(c), atol=1e-5)
    assert model.body_shape[0]["type"] == "mesh" and model.body_shape[1]["type"] == "box"


def test_mesh_sphere_volume_and_floating(device):
    trimesh = pytest.importorskip("trimesh")
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    b = BodyBuilder()
    b.add_mesh(ico.vertices, ico.faces, density=500.0, samples_per_axis=8)
    model = b.finalize(device)
    np.testing.assert_allclose(model.body_volume.numpy()[0], ico.volume, rtol=F32)
    np.testing.assert_allclose(model.body_inertia.numpy()[0], 500.0 * ico.moment_inertia, rtol=1e-5, atol=1e-7)
    # half a closed convex mesh of density 500 is submerged when its centre is at the surface
    solver = BodySolver()
    state = model.state()
    solver.eval_forces(model, FlatWater(), state)
    np.testing.assert_allclose(state.body_submerged_volume.numpy()[0], ico.volume / 2, rtol=2e-3)


def test_mesh_errors():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    with pytest.raises(WarpwaterError, match="not watertight"):
        BodyBuilder().add_mesh(box.vertices, box.faces[:-1], density=500.0)
    with pytest.raises(WarpwaterError, match="inward"):
        BodyBuilder().add_mesh(box.vertices, box.faces[:, ::-1], density=500.0)
    with pytest.raises(WarpwaterError, match="faces must index vertices"):
        BodyBuilder().add_mesh(box.vertices, box.faces + 100, density=500.0)
    with pytest.raises(WarpwaterError, match="vertices must be finite"):
        BodyBuilder().add_mesh(np.full((8, 3), np.nan), box.faces, density=500.0)


@pytest.mark.parametrize("call,match", [
    (lambda b: b.add_box((1, 1, 1)), "exactly one of density"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, mass=1.0), "exactly one of density"),
    (lambda b: b.add_box((1, 1, 1), density=-5.0), "density must be > 0"),
    (lambda b: b.add_box((1, 1, 1), density=float("nan")), "density must be finite"),
    (lambda b: b.add_sphere(1.0, mass=0.0), "mass must be > 0"),
    (lambda b: b.add_box((1, 0, 1), density=1.0), "half_extents must be > 0"),
    (lambda b: b.add_box((1, 1), density=1.0), r"half_extents must have shape \(3,\)"),
    (lambda b: b.add_sphere(-1.0, density=1.0), "radius must be > 0"),
    (lambda b: b.add_capsule(0.5, 0.0, density=1.0), "half_height must be > 0"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, orientation=(0, 0, 0, 0)), "orientation must be a non-zero"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, orientation=(0, 0, 1)), "orientation must be a quaternion"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, position=(0, float("inf"), 0)), "position must be finite"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, samples_per_axis=0), r"samples_per_axis\[0\] must be"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, samples_per_axis=4, sample_count=10), "not both"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, sample_count=0), "sample_count must be"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, linear_drag=-1.0), "linear_drag must be >= 0"),
    (lambda b: b.add_box((1, 1, 1), density=1.0, denisty=3.0), "unknown body option"),
])
def test_bad_inputs(call, match):
    b = BodyBuilder()
    with pytest.raises(WarpwaterError, match=match):
        call(b)
    assert b.body_count == 0


def test_empty_model_steps(device):
    model = BodyBuilder().finalize(device)
    s0, s1 = model.state(), model.state()
    BodySolver().step(model, FlatWater(), s0, s1, 0.01)
    assert model.body_count == 0 and s1.body_q.shape == (0,)
