"""examples/boat_worlds.py: the batched-worlds vectorised environment (device outputs, reward and
end flags from kernels, autoreset, the PD controller, the gymnasium adapter, bad input)."""

import importlib.util
import os
import sys

import numpy as np
import pytest
import warp as wp

from warpwater.core import WarpwaterError

EXAMPLE = os.path.join(os.path.dirname(__file__), "..", "..", "examples", "boat_worlds.py")


@pytest.fixture(scope="module")
def bw():
    spec = importlib.util.spec_from_file_location("boat_worlds", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["boat_worlds"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_outputs_and_reward(bw, rng, device):
    """Shapes, dtypes and device of every output; the reward equals -(x^2 + z^2) - c |clip(a)|^2
    recomputed in float64 from the returned pre-reset obs (float32 kernel: relative 1e-5)."""
    w = 6
    env = bw.BoatWorlds(w, device, seed=int(rng.integers(0, 1000)))
    obs, info = env.reset()
    assert isinstance(obs, wp.array) and obs.shape == (w, bw.OBS_SIZE) and obs.dtype == wp.float32
    assert obs.device == wp.get_device(device) and info == {}
    r0 = np.hypot(obs.numpy()[:, 0], obs.numpy()[:, 1])
    assert np.all(r0 <= env.params.init_radius + 1e-5)
    np.testing.assert_allclose(np.hypot(obs.numpy()[:, 4], obs.numpy()[:, 5]), 1.0, atol=1e-5)
    for _ in range(3):
        a = rng.uniform(-1.5, 1.5, (w, bw.ACTION_SIZE))
        obs, rew, term, trunc, info = env.step(wp.array(a.astype(np.float32), dtype=float, device=device))
        for arr, shape, dtype in ((obs, (w, bw.OBS_SIZE), wp.float32), (rew, (w,), wp.float32),
                                  (term, (w,), wp.bool), (trunc, (w,), wp.bool),
                                  (info["final_obs"], (w, bw.OBS_SIZE), wp.float32)):
            assert isinstance(arr, wp.array) and arr.shape == shape and arr.dtype == dtype
            assert arr.device == wp.get_device(device)
        fin = info["final_obs"].numpy().astype(np.float64)
        clipped = np.clip(a.astype(np.float32).astype(np.float64), -1, 1)
        ref = -(fin[:, 0] ** 2 + fin[:, 1] ** 2) - env.params.action_cost * (clipped ** 2).sum(1)
        np.testing.assert_allclose(rew.numpy(), ref, rtol=1e-5, atol=1e-6)
        assert not term.numpy().any() and not trunc.numpy().any()
        np.testing.assert_array_equal(obs.numpy(), info["final_obs"].numpy())  # nobody reset


def test_termination_truncation_autoreset(bw, rng):
    """Beyond the radius or capsized -> terminated and reset in the same step (final_obs keeps the
    end); the step limit -> truncated; other worlds carry on."""
    env = bw.BoatWorlds(4, "cpu", seed=3, max_steps=4)
    env.reset()
    q = env.s0.body_q.numpy().copy()
    q[1, :3] = [40.0, 0.0, 0.0]  # world 1 far off station
    q[2, 3:] = [1.0, 0.0, 0.0, 0.0]  # world 2 upside down (180 degrees about x)
    env.s0.body_q.assign(q)
    zero = np.zeros((4, 3))
    obs, rew, term, trunc, info = env.step(zero)
    t, fin, o = term.numpy(), info["final_obs"].numpy(), obs.numpy()
    assert t.tolist() == [False, True, True, False] and not trunc.numpy().any()
    assert fin[1, 0] > 30.0 and np.hypot(o[1, 0], o[1, 1]) <= env.params.init_radius + 1e-5
    assert env.episode_step.numpy().tolist() == [1, 0, 0, 1]
    for _ in range(3):
        obs, rew, term, trunc, info = env.step(zero)
    assert trunc.numpy().tolist() == [True, False, False, True] and not term.numpy().any()
    assert env.episode_step.numpy().tolist() == [0, 3, 3, 0]


def test_pd_controller_beats_drift(bw):
    """Over 8 s the PD station keeper's mean distance is under half of drifting with zero action
    (measured ~0.4x)."""
    env = bw.BoatWorlds(8, "cpu", seed=11)
    pd, _ = bw.run(env, 240, True)
    zero, _ = bw.run(env, 240, False)
    assert pd < 0.5 * zero, (pd, zero)


def test_bad_input(bw, device):
    with pytest.raises(WarpwaterError, match="num_worlds"):
        bw.BoatWorlds(0, device)
    with pytest.raises(WarpwaterError, match="num_worlds"):
        bw.BoatWorlds(-2, device)
    env = bw.BoatWorlds(3, device)
    env.reset()
    with pytest.raises(WarpwaterError, match=r"actions must have shape \(3, 3\)"):
        env.step(np.zeros((3, 2)))
    with pytest.raises(WarpwaterError, match="actions must be finite"):
        env.step(np.full((3, 3), np.nan))
    bad = np.zeros((3, 3), np.float32)
    bad[1, 2] = np.inf
    with pytest.raises(WarpwaterError, match="actions must be finite"):
        env.step(wp.array(bad, dtype=float, device=device))
    with pytest.raises(WarpwaterError, match=r"float32 array of shape \(3, 3\)"):
        env.step(wp.zeros((3, 3), dtype=wp.float64, device=device))
    if wp.get_device(device).is_cuda:
        with pytest.raises(WarpwaterError, match="actions live on cpu"):
            env.step(wp.zeros((3, 3), dtype=float, device="cpu"))
    with pytest.raises(SystemExit) as exc:
        bw.main(["--steps", "0"])
    assert exc.value.code == 2


def test_gymnasium_adapter(bw):
    """The VectorEnv: Box spaces, outputs inside them, seeded resets reproducible, SAME_STEP info."""
    import gymnasium

    env = bw.make_vector_env(4, "cpu", seed=2)
    assert isinstance(env, gymnasium.vector.VectorEnv) and env.num_envs == 4
    assert env.observation_space.shape == (4, bw.OBS_SIZE) and env.action_space.shape == (4, bw.ACTION_SIZE)
    obs, info = env.reset(seed=7)
    assert obs in env.observation_space and isinstance(info, dict)
    again, _ = env.reset(seed=7)
    np.testing.assert_array_equal(obs, again)
    other, _ = env.reset(seed=8)
    assert not np.array_equal(obs, other)
    env.action_space.seed(0)
    for _ in range(3):
        obs, rew, term, trunc, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert rew.shape == (4,) and rew.dtype == np.float32 and term.dtype == bool and trunc.dtype == bool
        assert info["final_obs"].shape == (4, bw.OBS_SIZE) and info["_final_obs"].dtype == bool
    assert env.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
