"""Stream-function flow generation: divergence, obstacle boundaries, potential flow past a cylinder,
the SOR sweep vs a float64 numpy reference, and bad input."""

import numpy as np
import pytest

from warpwater import WarpwaterError
from warpwater.flow import FlowMap, FlowProblem, StreamFunctionSolver, generate_flow
from warpwater.flow import reference as ref


def _ring(center, r, n=400):
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    nrm = np.stack([np.cos(th), np.sin(th)], axis=1)
    return np.asarray(center) + r * nrm, nrm


def river(rng, res=(161, 81)):
    # bend and width keep the channel inside the 10 m domain (|bend| + w/2 <= 4.5 m < 5 m - 2 cells),
    # so the banks, not the domain edge, bound it
    bend = rng.uniform(-1.0, 1.0, 2)
    line = [(-10.0, -0.5), (-3.0, bend[0]), (3.0, bend[1]), (10.0, 0.3)]
    rock = (rng.uniform(-1.0, 1.0), rng.uniform(-0.5, 0.5), rng.uniform(0.8, 1.2))
    poly = np.array([(5.5, 0.2), (7.0, 0.5), (6.6, 1.7), (5.6, 1.4)]) + rng.uniform(-0.3, 0.3, 2)
    fm, info = generate_flow((20.0, 10.0), (0.0, 0.0), res, centerline=line, width=rng.uniform(6.0, 7.0),
                             speed=rng.uniform(0.6, 1.8), circles=[rock], polygons=[poly])
    return fm, info, rock, poly


def test_generated_field_is_divergence_free_and_tangent_to_rocks(rng):
    fm, info, rock, poly = river(rng)
    assert info.converged and info.iterations > 0
    h = fm.spacing[0]
    # net flux through closed circles in open water ~ 0 (bilinear interpolation of a discretely
    # divergence-free field: a few 1e-3 of the mean |u|). Rings that reach a bank (where the random
    # bend puts it) cross the velocity jump to the still bank and are skipped; at least one is checked.
    u_max = np.abs(fm.values).max()
    checked = 0
    for c, r in [((-7.0, 0.0), 1.5), ((2.0, -2.0), 0.6), ((-4.0, 1.0), 1.0)]:
        pts, nrm = _ring(c, r)
        u = fm.sample(pts)
        speed = np.linalg.norm(u, axis=1)
        if speed.min() < 0.05 * u_max:  # the ring reaches still water (a bank)
            continue
        checked += 1
        assert abs((u * nrm).sum(1).mean()) < 5e-3 * speed.mean(), c
    assert checked >= 1
    # flux through any arc of the rock's outline = psi difference of its ends: psi is constant on the
    # rock, so it varies by O(u h) on r = R (vs U 2 R through the same chord without the rock)
    psi = fm.stream_function[..., None]
    pts, _ = _ring(rock[:2], rock[2])
    on = ref.bilinear(psi, fm.origin, fm.spacing, pts)[:, 0]
    pts3, _ = _ring(rock[:2], rock[2] + 4 * h)
    off = ref.bilinear(psi, fm.origin, fm.spacing, pts3)[:, 0]
    u_ref = np.abs(fm.values).max()
    assert np.ptp(on) < 0.15 * u_ref * 2 * rock[2], (np.ptp(on), u_ref)
    assert np.ptp(off) > 3 * np.ptp(on)  # the check can fail: just off the rock psi does vary
    # the polygon too: psi along its outline (shrunk by 10 % towards the centroid, so a bilinear
    # sample never reaches across a convex corner) nearly constant, unlike on the outline grown by 60 %
    c = poly.mean(axis=0)
    edge = np.concatenate([np.linspace(poly[k], poly[(k + 1) % 4], 20) for k in range(4)])
    on = ref.bilinear(psi, fm.origin, fm.spacing, c + 0.9 * (edge - c))[:, 0]
    off = ref.bilinear(psi, fm.origin, fm.spacing, c + 1.6 * (edge - c))[:, 0]
    assert np.ptp(on) < 0.25 * np.ptp(off), (np.ptp(on), np.ptp(off))
    # no water through banks: psi outside the channel is 0 (right) or Q (left)
    np.testing.assert_allclose(sorted([fm.stream_function[1, 80], fm.stream_function[-2, 80]]),
                               [0.0, info.discharge], atol=1e-6 * info.discharge)


def test_potential_flow_past_a_cylinder(rng):
    """Uniform stream U past a circle of radius R: u = U (1 + R^2 / r^2) at the shoulders (2 U on the
    rock), stagnation in front; grid h = R / 10, the rock a staircase, domain 20 R: 6 % tolerance."""
    U, R = rng.uniform(0.5, 2.0), 1.0
    fm, info = generate_flow((20.0, 20.0), (0.0, 0.0), (201, 201), circles=[(0.0, 0.0, R)], speed=U)
    assert info.converged
    for r in (1.3, 1.6, 2.5):
        u = fm.sample(np.array([[0.0, r], [0.0, -r]]))
        np.testing.assert_allclose(u[:, 0], U * (1 + R ** 2 / r ** 2), rtol=0.06)
        np.testing.assert_allclose(u[:, 1], 0.0, atol=0.03 * U)
    front = fm.sample(np.array([[-1.3, 0.0]]))[0]
    np.testing.assert_allclose(front[0], U * (1 - R ** 2 / 1.3 ** 2), atol=0.06 * U)


def test_narrows_speed_up(rng):
    """Same discharge through a channel half blocked by a rock: the mean speed beside it rises."""
    fm, info = generate_flow((20.0, 8.0), (0.0, 0.0), (161, 65), centerline=[(-10.0, 0.0), (10.0, 0.0)],
                             width=6.0, speed=1.0, profile_exponent=8.0, circles=[(0.0, -1.5, 1.4)])
    up = fm.sample(np.stack([np.full(41, -8.0), np.linspace(-2.9, 2.9, 41)], 1))[:, 0]
    side = fm.sample(np.stack([np.zeros(41), np.linspace(0.0, 2.9, 41)], 1))[:, 0]
    assert side.mean() > 1.3 * up.mean()
    # the plug-like inflow profile is the prescribed u(s) = U (1 - |2 s / w|^8)
    s = np.linspace(-2.5, 2.5, 11)
    prof = fm.sample(np.stack([np.full(11, -9.5), s], 1))[:, 0]
    np.testing.assert_allclose(prof, 1.0 - np.abs(2 * s / 6.0) ** 8, atol=0.05)


def test_sor_sweeps_match_float64_reference(rng):
    pb = FlowProblem((10.0, 6.0), resolution=(41, 25), centerline=[(-5, 0.0), (5, rng.uniform(-1, 1))],
                     width=4.0, speed=rng.uniform(0.5, 2.0), circles=[(0.5, 0.0, 0.7)])
    sol = StreamFunctionSolver(pb, "cpu")
    sol.setup()
    psi0, f, mask = sol.psi.numpy().copy(), sol.f.numpy().copy(), sol.mask.numpy().copy()  # CPU views
    omega = rng.uniform(1.2, 1.9)
    sol.sweep(omega, 40)
    want = ref.sor(psi0, f, mask, sol.spacing, omega, 40)
    np.testing.assert_allclose(sol.psi.numpy(), want, atol=2e-6 * pb.discharge)  # float32 round-off
    assert np.abs(want - psi0).max() > 1e-3 * pb.discharge  # the sweeps did change psi


@pytest.mark.parametrize("kwargs, match", [
    (dict(centerline=[(0.0, 0.0)], width=2.0), "at least 2 points"),
    (dict(centerline=[(0.0, 0.0), (1.0, 0.0)], width=0.0), "width"),
    (dict(centerline=[(0.0, 0.0), (1.0, 0.0)], width=-1.0), "width"),
    (dict(centerline=[(0.0, 0.0), (1.0, 0.0)]), "width"),
    (dict(centerline=[(0.0, 0.0), (0.0, 0.0), (1.0, 0.0)], width=2.0), "coincide"),
    (dict(centerline=[(0.0, np.nan), (1.0, 0.0)], width=2.0), "centerline"),
    (dict(circles=[(30.0, 0.0, 1.0)]), "outside the flow domain"),
    (dict(circles=[(0.0, 0.0, -1.0)]), "radii"),
    (dict(polygons=[[(0, 0), (1, 0), (1, 40)]]), "outside the flow domain"),
    (dict(polygons=[[(0, 0), (1, 0)]]), "K >= 3"),
    (dict(profile_exponent=0.5), "profile_exponent"),
])
def test_bad_generator_input(kwargs, match):
    with pytest.raises(WarpwaterError, match=match):
        generate_flow((20.0, 10.0), (0.0, 0.0), (9, 9), **kwargs)


def test_bad_flow_maps(tmp_path):
    with pytest.raises(WarpwaterError, match="finite|NaN|nan"):
        FlowMap(np.full((4, 4, 2), np.nan))
    with pytest.raises(WarpwaterError, match="two channels"):
        FlowMap(np.zeros((4, 4, 3)))
    with pytest.raises(WarpwaterError, match="two channels"):
        FlowMap(np.zeros((4, 4)))
    with pytest.raises(WarpwaterError, match="size"):
        FlowMap(np.zeros((1, 4, 2)))
    with pytest.raises(WarpwaterError, match="size"):
        FlowMap(np.zeros((4, 4, 2)), size=(0.0, 3.0))
    np.save(tmp_path / "rgb.npy", np.zeros((5, 5, 3), dtype=np.float32))
    with pytest.raises(WarpwaterError, match="two channels"):
        FlowMap.from_file(tmp_path / "rgb.npy")
    bad = np.zeros((5, 5, 2))
    bad[2, 3, 1] = np.inf
    np.save(tmp_path / "inf.npy", bad)
    with pytest.raises(WarpwaterError, match="finite"):
        FlowMap.from_file(tmp_path / "inf.npy")
    with pytest.raises(WarpwaterError, match="does not exist"):
        FlowMap.from_file(tmp_path / "missing.npy")
    pil = pytest.importorskip("PIL.Image")
    pil.fromarray(np.zeros((6, 6), dtype=np.uint8), mode="L").save(tmp_path / "grey.png")
    with pytest.raises(WarpwaterError, match="R and G channels"):
        FlowMap.from_file(tmp_path / "grey.png")


def test_flow_map_files_round_trip(rng, tmp_path):
    vals = rng.uniform(-1.5, 1.5, (7, 9, 2))
    fm = FlowMap(vals, center=(1.0, -2.0), size=(8.0, 6.0))
    fm.save_npy(tmp_path / "f.npy")
    back = FlowMap.from_file(tmp_path / "f.npy", center=(1.0, -2.0), size=(8.0, 6.0))
    np.testing.assert_array_equal(back.values, fm.values)
    pytest.importorskip("PIL")
    fm.save_image(tmp_path / "f.png", max_speed=2.0)
    img = FlowMap.from_file(tmp_path / "f.png", size=(8.0, 6.0), max_speed=2.0)
    np.testing.assert_allclose(img.values, vals, atol=2.0 / 255 + 1e-6)  # 8-bit quantisation step


def test_residual_is_the_row_max_in_bands(rng):
    """The SOR residual (max |r| over fluid nodes, scaled by h^2 / Q) equals its float64 value from
    the solver's own psi, f and mask, with the rows in two bands and in one: each row's max is its
    own slot (no atomic across bands; a lost update once let psi_0 pass as converged). Tolerance:
    r sums 5 float32 terms of size ~cx |psi|: 8 u cx max|psi| absolute, u = 2^-24."""
    from warpwater import cpu_threads

    U = rng.uniform(0.5, 2.0)
    problem = FlowProblem((20.0, 20.0), (0.0, 0.0), (161, 161), circles=[(rng.uniform(-3, 3), rng.uniform(-3, 3), 1.0)],
                          speed=U)
    solver = StreamFunctionSolver(problem, device="cpu")
    solver.setup()
    solver.sweep(1.5, 3)
    psi, f, mask = (a.numpy().astype(np.float64) for a in (solver.psi, solver.f, solver.mask))
    cx, cz = 1.0 / solver.spacing[0] ** 2, 1.0 / solver.spacing[1] ** 2
    r = np.zeros_like(psi)
    r[1:-1, 1:-1] = (cx * (psi[1:-1, 2:] + psi[1:-1, :-2] - 2 * psi[1:-1, 1:-1])
                     + cz * (psi[2:, 1:-1] + psi[:-2, 1:-1] - 2 * psi[1:-1, 1:-1]) - f[1:-1, 1:-1])
    ref_max = np.abs(np.where(mask == 0, r, 0.0)).max()
    scale = min(solver.spacing) ** 2 / problem.discharge
    tol = 8 * 2.0**-24 * cx * np.abs(psi).max() * scale
    before = cpu_threads.cpu_threads()
    try:
        for n in (1, 2):
            cpu_threads.set_cpu_threads(n)
            for _ in range(20):
                assert abs(solver.residual() - ref_max * scale) <= tol, n
    finally:
        cpu_threads.set_cpu_threads(before)
    assert ref_max * scale > 100 * tol  # not a trivially small residual


def test_setup_is_the_same_on_cpu_and_cuda():
    """Nodes exactly on a rock's outline (here (0, +-1), (+-0.6, +-0.8) on a 0.1 m grid) are rock on
    every device: the inside test allows 1e-4 of a cell, far above the float32 rounding of |x - c|
    (a few 1e-7 m) by which CPU and CUDA (fused multiply-adds) differ. Without it CUDA left the
    shoulder nodes in the water and the velocity at r = 1.3 R came out 7 % low."""
    import warp as wp

    if not wp.is_cuda_available():
        pytest.skip("needs a CUDA device")
    problem = FlowProblem((20.0, 20.0), (0.0, 0.0), (201, 201), circles=[(0.0, 0.0, 1.0)], speed=1.0)
    out = []
    for device in ("cpu", "cuda:0"):
        s = StreamFunctionSolver(problem, device=device)
        s.setup()
        out.append((s.mask.numpy(), s.psi.numpy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    assert np.abs(out[0][1] - out[1][1]).max() <= 1e-6 * np.abs(out[0][1]).max()
