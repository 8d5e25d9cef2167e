"""Batched worlds (bodies.worlds, waves.world_seas): W worlds stepped together equal each world
stepped alone; the external wrench; per-world resets; bad input."""

import numpy as np
import pytest
import warp as wp

from warpwater.bodies import BodySolver, BodySpec, build_bodies, build_worlds, reset_worlds
from warpwater.core import WarpwaterError
from warpwater.waves import FlatWater, GerstnerWaves, SineWaves
from warpwater.waves.world_seas import WorldSeas

TEMPLATE = [
    BodySpec("box", density=450.0, half_extents=(0.9, 0.3, 0.5), samples_per_axis=3),
    BodySpec("sphere", density=600.0, radius=0.4, position=(2.5, 0.0, 0.0)),  # hull buoyancy
]
DT = 1.0 / 60.0


def random_start(rng, n):
    """Poses near the water line with small random tilts, random twists (float64 draws)."""
    pos = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-3, 3, n)])
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(-0.3, 0.3, n)
    quat = np.column_stack([axis * np.sin(ang / 2)[:, None], np.cos(ang / 2)])
    twist = np.column_stack([rng.uniform(-0.5, 0.5, (n, 3)), rng.uniform(-0.3, 0.3, (n, 3))])
    fext = np.column_stack([rng.uniform(-800, 800, (n, 3)), rng.uniform(-200, 200, (n, 3))])
    return [a.astype(np.float32) for a in (np.column_stack([pos, quat]), twist, fext)]


def run_steps(model, water, q, qd, fext, t0, steps, solver):
    s0, s1 = model.state(), model.state()
    s0.body_q.assign(q)
    s0.body_qd.assign(qd)
    for s in (s0, s1):
        s.body_f_ext.assign(fext)
    for k in range(steps):
        solver.step(model, water, s0, s1, DT, t0 + k * DT)
        s0, s1 = s1, s0
    return s0.body_q.numpy().copy(), s0.body_qd.numpy().copy()


def test_worlds_equal_each_world_alone(rng, device):
    """W = 5 worlds (own Gerstner seeds, random starts and external wrenches) stepped together
    for 24 steps across a time-anchor change (t = 7.8 .. 8.2 s) equal each world stepped alone on
    its own sea with the same substeps, and the W = 1 WorldSeas path. On the CPU bit for bit: a
    body reads only its own world's sea (the child's own height query on the child's own rows,
    re-anchored by the same float64 formula) and sums its samples in index order, alone or not.
    On CUDA the per-body sums are float32 atomics in varying order: ~32 eps32 |F| per substep,
    which moves a pose by far less than 1e-5 m over 0.4 s; bound 1e-4."""
    w_count, steps, t0 = 5, 24, 7.8
    seeds = rng.choice(10000, w_count, replace=False)
    seas = WorldSeas.from_wind(w_count, seeds=seeds, wind_speed=float(rng.uniform(6, 10)), count=6, steepness=0.6)
    model = build_worlds(TEMPLATE, w_count, device)
    solver = BodySolver(substeps=2)
    nb = len(TEMPLATE)
    q, qd, fext = random_start(rng, w_count * nb)
    bq, bqd = run_steps(model, seas, q, qd, fext, t0, steps, solver)
    assert np.isfinite(bq).all() and np.abs(bq[:, 1]).max() < 3.0  # floating, not flown off
    exact = wp.get_device(device).is_cpu
    alone = build_bodies(TEMPLATE, device=device)
    assert solver.substeps_for(alone, DT) == solver.substeps_for(model, DT)
    one = build_worlds(TEMPLATE, 1, device)
    for w in range(w_count):
        sl = slice(w * nb, (w + 1) * nb)
        for m, water in ((alone, seas.world(w)), (one, WorldSeas([seas.world(w)]))):
            aq, aqd = run_steps(m, water, q[sl], qd[sl], fext[sl], t0, steps, solver)
            if exact:
                assert np.array_equal(aq, bq[sl]) and np.array_equal(aqd, bqd[sl]), (w, np.abs(aq - bq[sl]).max())
            else:
                np.testing.assert_allclose(aq, bq[sl], atol=1e-4)
                np.testing.assert_allclose(aqd, bqd[sl], atol=1e-4)
    # not vacuous: world 1's bodies on world 0's sea move otherwise
    other, _ = run_steps(alone, seas.world(0), q[nb:2 * nb], qd[nb:2 * nb], fext[nb:2 * nb], t0, steps, solver)
    assert np.abs(other - bq[nb:2 * nb]).max() > 1e-3


@pytest.mark.parametrize("kind", ["gerstner", "sines", "flat"])
def test_world_seas_sample_equals_child(rng, kind):
    """sample_world(p, w, xz, t) == the child's own sample, bit for bit, at small and large t
    (large t re-anchors every world's phases in one float64 pass)."""
    n = 4
    if kind == "gerstner":
        seas = WorldSeas([GerstnerWaves.from_wind(seed=int(s), count=5, steepness=0.7) for s in rng.integers(0, 999, n)])
    elif kind == "sines":
        seas = WorldSeas([SineWaves.fbm(octaves=5, seed=int(s), sharpness=1.5, warp=0.3) for s in rng.integers(0, 999, n)])
    else:
        seas = WorldSeas([FlatWater(level=float(v)) for v in rng.uniform(-1, 1, n)])
    xz = rng.uniform(-60, 60, (64, 2))
    wi = rng.integers(0, n, 64)
    for t in (float(rng.uniform(0, 8)), float(rng.uniform(1e5, 1e6))):
        got = seas.evaluate(xz, wi, t).numpy()
        for w in range(n):
            ref = seas.world(w).evaluate(xz[wi == w], t).numpy()
            for key in ref:
                assert np.array_equal(got[key][wi == w], ref[key]), (kind, key, t)


def test_external_wrench_matches_analytic(rng):
    """A box in the air (no water reached) under gravity plus a constant force F and torque tau
    about a principal axis. Semi-implicit Euler with h: v_n = v0 + n h a, x_n = x0 + n h v0 +
    h^2 a n (n + 1) / 2 (a = F / m + g), omega_n = n h tau / I_yy (no gyroscopic term about a
    principal axis). float32 adds ~eps32 |x| ~ 1e-5 m of rounding per step at |x| ~ 100 m:
    bound 5e-4 m after 120 steps; against the exact x0 + v0 t + a t^2 / 2 the scheme's own error
    a t h / 2 is added to that bound."""
    half = rng.uniform(0.2, 0.6, 3)
    x0 = np.array([rng.uniform(-5, 5), 100.0, rng.uniform(-5, 5)])
    v0 = rng.uniform(-2, 2, 3)
    model = build_bodies([BodySpec("box", density=float(rng.uniform(300, 900)), half_extents=tuple(half),
                                   position=tuple(x0), linear_velocity=tuple(v0))], device="cpu")
    m = float(model.host_mass[0])
    force = rng.uniform(-2, 2, 3) * m
    tau_y = float(rng.uniform(-1, 1)) * m
    i_yy = m * ((2 * half[0]) ** 2 + (2 * half[2]) ** 2) / 12.0
    solver = BodySolver(substeps=1)
    s0, s1 = model.state(), model.state()
    for s in (s0, s1):
        s.body_f_ext.assign(np.array([[*force, 0.0, tau_y, 0.0]], dtype=np.float32))
    steps, h = 120, DT
    for k in range(steps):
        solver.step(model, FlatWater(), s0, s1, h, k * h)
        s0, s1 = s1, s0
    a = force / m + np.array([0.0, -solver.gravity, 0.0])
    n = steps
    x_disc = x0 + n * h * v0 + h * h * a * n * (n + 1) / 2
    q, qd = s0.body_q.numpy()[0], s0.body_qd.numpy()[0]
    np.testing.assert_allclose(q[:3], x_disc, atol=5e-4)
    np.testing.assert_allclose(qd[:3], v0 + n * h * a, atol=1e-4)
    np.testing.assert_allclose(qd[3:], [0.0, n * h * tau_y / i_yy, 0.0], rtol=1e-4, atol=1e-5)
    t = n * h
    exact = x0 + v0 * t + 0.5 * a * t * t
    assert np.all(np.abs(q[:3] - exact) <= np.abs(a) * t * h / 2 + 5e-4)


def test_reset_subset_leaves_others_untouched(rng):
    """reset_worlds on a mask rewrites the selected worlds' bodies (to the model's start) and no
    other (exact); set_worlds replaces selected seas only (others' samples bit-identical)."""
    w_count, nb = 4, len(TEMPLATE)
    model = build_worlds(TEMPLATE, w_count, "cpu")
    seas = WorldSeas.from_wind(w_count, seeds=rng.choice(999, w_count, replace=False), count=5, steepness=0.5)
    solver = BodySolver()
    s0, s1 = model.state(), model.state()
    for k in range(5):
        solver.step(model, seas, s0, s1, DT, k * DT)
        s0, s1 = s1, s0
    s0.body_f_ext.fill_(1.0)
    before_q, before_qd = s0.body_q.numpy().copy(), s0.body_qd.numpy().copy()
    mask = np.array([True, False, True, False])
    reset_worlds(model, s0, mask)
    q, qd, fx = s0.body_q.numpy(), s0.body_qd.numpy(), s0.body_f_ext.numpy()
    start_q, start_qd = model.body_q.numpy(), model.body_qd.numpy()
    for w in range(w_count):
        sl = slice(w * nb, (w + 1) * nb)
        if mask[w]:
            assert np.array_equal(q[sl], start_q[sl]) and np.array_equal(qd[sl], start_qd[sl])
            assert np.all(fx[sl] == 0.0)
        else:
            assert np.array_equal(q[sl], before_q[sl]) and np.array_equal(qd[sl], before_qd[sl])
            assert np.all(fx[sl] == 1.0)
    # new seas for world 1 (set_world), then worlds 0 and 3 (reset_worlds with seeds): the others' samples stay
    xz = rng.uniform(-30, 30, (32, 2))
    wi = np.repeat(np.arange(w_count), 8)
    old = seas.evaluate(xz, wi, 3.0).numpy()["displacement"].copy()
    new_sea = GerstnerWaves.from_wind(seed=4242, count=5, steepness=0.5)
    seas.set_world(1, new_sea)
    got = seas.evaluate(xz, wi, 3.0).numpy()["displacement"].copy()
    assert np.array_equal(got[wi != 1], old[wi != 1])
    assert np.array_equal(got[wi == 1], new_sea.evaluate(xz[wi == 1], 3.0).numpy()["displacement"])
    assert not np.array_equal(got[wi == 1], old[wi == 1])
    reset_worlds(model, s0, [0, 3], seas=seas, seeds=[77, 78])
    again = seas.evaluate(xz, wi, 3.0).numpy()["displacement"]
    kept = (wi == 1) | (wi == 2)
    assert np.array_equal(again[kept], got[kept]) and not np.array_equal(again[wi == 0], got[wi == 0])
    ref = GerstnerWaves.from_wind(seed=78, count=5, steepness=0.5).evaluate(xz[wi == 3], 3.0).numpy()["displacement"]
    assert np.array_equal(again[wi == 3], ref)


def test_bad_input():
    with pytest.raises(WarpwaterError, match="world_count"):
        build_worlds(TEMPLATE, 0)
    with pytest.raises(WarpwaterError, match="world_count"):
        build_worlds(TEMPLATE, -3)
    with pytest.raises(WarpwaterError, match="world_count"):
        build_worlds(TEMPLATE, 2.5)
    with pytest.raises(WarpwaterError, match="template"):
        build_worlds([], 2)
    with pytest.raises(WarpwaterError, match="world_count"):
        WorldSeas.from_wind(0)
    with pytest.raises(WarpwaterError, match="seas must hold at least one"):
        WorldSeas([])
    with pytest.raises(WarpwaterError, match=r"seas\[1\] must be a GerstnerWaves"):
        WorldSeas([GerstnerWaves.from_wind(count=4), SineWaves.fbm(octaves=4)])
    with pytest.raises(WarpwaterError, match=r"seas\[1\] has 5 waves"):
        WorldSeas([GerstnerWaves.from_wind(count=4), GerstnerWaves.from_wind(count=5)])
    with pytest.raises(WarpwaterError, match="takes seeds"):
        WorldSeas.from_wind(2, seed=3)
    with pytest.raises(WarpwaterError, match="seeds must be 2"):
        WorldSeas.from_wind(2, seeds=[1, 2, 3])
    seas = WorldSeas.from_wind(2, count=4)
    with pytest.raises(WarpwaterError, match="worlds must be distinct world indices"):
        seas.set_worlds([2], [GerstnerWaves.from_wind(count=4)])
    with pytest.raises(WarpwaterError, match=r"models\[0\] has 3 waves"):
        seas.set_world(0, GerstnerWaves.from_wind(count=3))
    solver = BodySolver()
    batched = build_worlds(TEMPLATE, 2, "cpu")
    plain = build_bodies(TEMPLATE, device="cpu")
    s0, s1 = batched.state(), batched.state()
    with pytest.raises(WarpwaterError, match="model holds 2 worlds: water_model must be a WorldSeas"):
        solver.step(batched, FlatWater(), s0, s1, DT)
    with pytest.raises(WarpwaterError, match="water_model has 3 worlds but the model 2"):
        solver.step(batched, WorldSeas.from_wind(3, count=4), s0, s1, DT)
    p0, p1 = plain.state(), plain.state()
    with pytest.raises(WarpwaterError, match="model has no worlds"):
        solver.step(plain, seas, p0, p1, DT)
    from warpwater.bodies.buoyancy import eval_water_wrench

    with pytest.raises(WarpwaterError, match="model has no worlds"):
        eval_water_wrench(plain, seas, p0, 0.0, 1000.0, 9.81)
    with pytest.raises(WarpwaterError, match="worlds must be world indices"):
        reset_worlds(batched, s0, [5])
    with pytest.raises(WarpwaterError, match="boolean worlds mask must have shape"):
        reset_worlds(batched, s0, np.array([True]))
    with pytest.raises(WarpwaterError, match="needs a batched model"):
        reset_worlds(plain, p0, [0])


def test_reseed_many_worlds(rng):
    """Reseeding more than 16 worlds at once (one upload of every struct) gives every world the
    factory's sea for its new seed, bit for bit."""
    n = 20
    seas = WorldSeas.from_wind(n, count=4, steepness=0.5)
    xz = rng.uniform(-40, 40, (n, 2))
    wi = np.arange(n)
    seas.evaluate(xz, wi, 1.0)  # device arrays exist before the change
    seeds = rng.choice(100000, n, replace=False)
    seas.reseed(wi, seeds)
    got = seas.evaluate(xz, wi, 1.0).numpy()["displacement"]
    for w in range(n):
        ref = GerstnerWaves.from_wind(seed=int(seeds[w]), count=4, steepness=0.5).evaluate(xz[w:w + 1], 1.0)
        assert np.array_equal(got[w], ref.numpy()["displacement"][0]), w


def test_external_wrench_set_once_stays_on_through_state_swaps():
    """A wrench set on the first state only acts on every step of an s0 / s1 ping-pong (step copies it
    with the pose), exactly as when it is set on both states."""
    spec = BodySpec("box", density=500.0, half_extents=(0.3, 0.3, 0.3), position=(0.0, 50.0, 0.0))
    runs = []
    for both in (False, True):
        model = build_bodies([spec], device="cpu")
        s0, s1 = model.state(), model.state()
        for s in (s0, s1) if both else (s0,):
            s.body_f_ext.assign(np.array([[40.0, 0.0, -25.0, 0.0, 3.0, 0.0]], dtype=np.float32))
        for k in range(9):
            BodySolver(substeps=1).step(model, FlatWater(), s0, s1, DT, k * DT)
            s0, s1 = s1, s0
        runs.append(s0.body_q.numpy().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
