"""Batched worlds for learning: W boats, each on its own Gerstner sea, kept on station.

:class:`BoatWorlds` is a gymnasium-style vectorised environment over one batched
``BodyModel`` (``warpwater.bodies.build_worlds``) and a ``WorldSeas`` (one wind-wave seed per
world), stepped together in the same launches. Everything per world runs in Warp kernels and
stays on the device: ``reset()`` returns ``(obs, info)`` and ``step(actions)`` returns
``(obs, reward, terminated, truncated, info)`` as ``wp.array``s.

World w: a 4 m x 0.8 m x 1.6 m box boat (density 500 kg/m^3: half its height under water) whose
station is the origin of its own world, pushed by a constant per-world wind force (random
direction and magnitude, drawn at each reset) and by its thrusters:

* action (W, 3) in [-1, 1] (clipped): surge and sway force along the boat's horizontal bow and
  beam axes, times ``max_force`` [N], and yaw torque times ``max_torque`` [N m], applied at the
  centre of mass (``state.body_f_ext``) in every substep;
* observation (W, 9): x, z offset from the station [m], vx, vz [m/s], cos and sin of the heading
  psi = atan2(-b_z, b_x) (b the bow axis), yaw rate omega_y [rad/s], roll = asin(s_y) and pitch =
  asin(b_y) [rad] (s the beam axis);
* reward = -(x^2 + z^2) - action_cost |a|^2 (a the clipped action);
* terminated: drifted beyond ``radius`` from the station, capsized (boat up axis y < 0) or a
  non-finite pose; truncated after ``max_steps`` steps;
* finished worlds are reset in the same step (gymnasium's SAME_STEP autoreset): the returned obs
  is the new episode's first, ``info["final_obs"]`` holds every world's obs before the reset. A
  reset draws a pose within ``init_radius`` of the station, a random heading and a new wind.

:func:`make_vector_env` wraps it as a ``gymnasium.vector.VectorEnv`` (numpy outputs, Box spaces)
when gymnasium is installed.

Run: python examples/boat_worlds.py [--device cuda:0] [--worlds 64] [--steps 600]
prints the mean station error of a PD station-keeping controller and of zero action, and steps/s.
"""

import argparse
import time

import numpy as np
import warp as wp

from warpwater.bodies import BodySolver, BodySpec, build_worlds
from warpwater.core import WarpwaterError, check_int, check_positive, resolve_device
from warpwater.waves.world_seas import WorldSeas

OBS_SIZE = 9
ACTION_SIZE = 3
HALF_EXTENTS = (2.0, 0.4, 0.8)  # [m]
DENSITY = 500.0  # [kg/m^3]


@wp.struct
class BoatParams:
    max_force: float  # [N] at |action| = 1
    max_torque: float  # [N m]
    action_cost: float
    radius: float  # [m] termination distance
    init_radius: float  # [m] reset offset range
    wind_min: float  # [N] wind force range
    wind_max: float
    max_steps: int


@wp.func
def boat_axes(q: wp.quat):
    """(bow, up, beam) axes of the boat in world."""
    return wp.quat_rotate(q, wp.vec3(1.0, 0.0, 0.0)), wp.quat_rotate(q, wp.vec3(0.0, 1.0, 0.0)), \
        wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))


@wp.func
def clipped_action(actions: wp.array2d(dtype=float), w: int) -> wp.vec3:
    return wp.vec3(wp.clamp(actions[w, 0], -1.0, 1.0), wp.clamp(actions[w, 1], -1.0, 1.0),
                   wp.clamp(actions[w, 2], -1.0, 1.0))


@wp.kernel
def apply_actions(
    p: BoatParams,
    actions: wp.array2d(dtype=float),
    wind: wp.array(dtype=wp.vec3),
    body_q: wp.array(dtype=wp.transform),
    body_f_ext: wp.array(dtype=wp.spatial_vector),
    bad: wp.array(dtype=wp.int32),
):
    """Thrust (surge, sway along the horizontal bow / beam axes), yaw torque, plus the wind."""
    w = wp.tid()
    if not (wp.isfinite(actions[w, 0]) and wp.isfinite(actions[w, 1]) and wp.isfinite(actions[w, 2])):
        bad[0] = 1
        body_f_ext[w] = wp.spatial_vector()
        return
    a = clipped_action(actions, w)
    bow, up, beam = boat_axes(wp.transform_get_rotation(body_q[w]))
    h = wp.normalize(wp.vec3(bow[0], 0.0, bow[2]) + wp.vec3(1.0e-12, 0.0, 0.0))
    side = wp.vec3(-h[2], 0.0, h[0])
    force = p.max_force * (a[0] * h + a[1] * side) + wind[w]
    body_f_ext[w] = wp.spatial_vector(force, wp.vec3(0.0, p.max_torque * a[2], 0.0))


@wp.func
def write_obs(obs: wp.array2d(dtype=float), w: int, pose: wp.transform, qd: wp.spatial_vector):
    x = wp.transform_get_translation(pose)
    bow, up, beam = boat_axes(wp.transform_get_rotation(pose))
    psi = wp.atan2(-bow[2], bow[0])
    v = wp.spatial_top(qd)
    obs[w, 0] = x[0]
    obs[w, 1] = x[2]
    obs[w, 2] = v[0]
    obs[w, 3] = v[2]
    obs[w, 4] = wp.cos(psi)
    obs[w, 5] = wp.sin(psi)
    obs[w, 6] = wp.spatial_bottom(qd)[1]
    obs[w, 7] = wp.asin(wp.clamp(beam[1], -1.0, 1.0))
    obs[w, 8] = wp.asin(wp.clamp(bow[1], -1.0, 1.0))


@wp.func
def reset_boat(p: BoatParams, w: int, key: int, body_q: wp.array(dtype=wp.transform),
               body_qd: wp.array(dtype=wp.spatial_vector), body_f_ext: wp.array(dtype=wp.spatial_vector),
               wind: wp.array(dtype=wp.vec3)):
    """New episode of world w: pose within init_radius, random heading, at rest, new wind."""
    rng = wp.rand_init(key, w)
    r = p.init_radius * wp.sqrt(wp.randf(rng))
    a = 6.283185307 * wp.randf(rng)
    psi = 6.283185307 * wp.randf(rng) - 3.141592654
    q = wp.quat_from_axis_angle(wp.vec3(0.0, 1.0, 0.0), psi)
    body_q[w] = wp.transform(wp.vec3(r * wp.cos(a), 0.0, r * wp.sin(a)), q)
    body_qd[w] = wp.spatial_vector()
    body_f_ext[w] = wp.spatial_vector()
    wa = 6.283185307 * wp.randf(rng)
    f = p.wind_min + (p.wind_max - p.wind_min) * wp.randf(rng)
    wind[w] = wp.vec3(f * wp.cos(wa), 0.0, f * wp.sin(wa))


@wp.kernel
def reset_all(p: BoatParams, key: int, body_q: wp.array(dtype=wp.transform),
              body_qd: wp.array(dtype=wp.spatial_vector), body_f_ext: wp.array(dtype=wp.spatial_vector),
              wind: wp.array(dtype=wp.vec3), episode_step: wp.array(dtype=wp.int32), obs: wp.array2d(dtype=float)):
    w = wp.tid()
    reset_boat(p, w, key, body_q, body_qd, body_f_ext, wind)
    episode_step[w] = 0
    write_obs(obs, w, body_q[w], body_qd[w])


@wp.kernel
def finish_step(
    p: BoatParams,
    key: int,
    actions: wp.array2d(dtype=float),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_f_ext: wp.array(dtype=wp.spatial_vector),
    wind: wp.array(dtype=wp.vec3),
    episode_step: wp.array(dtype=wp.int32),
    obs: wp.array2d(dtype=float),
    final_obs: wp.array2d(dtype=float),
    reward: wp.array(dtype=float),
    terminated: wp.array(dtype=wp.bool),
    truncated: wp.array(dtype=wp.bool),
):
    """Observation, reward and end flags of world w after the step; reset it if it ended."""
    w = wp.tid()
    pose = body_q[w]
    write_obs(final_obs, w, pose, body_qd[w])
    x = wp.transform_get_translation(pose)
    bow, up, beam = boat_axes(wp.transform_get_rotation(pose))
    a = clipped_action(actions, w)
    d2 = x[0] * x[0] + x[2] * x[2]
    reward[w] = -d2 - p.action_cost * wp.dot(a, a)
    finite = wp.isfinite(x[0]) and wp.isfinite(x[1]) and wp.isfinite(x[2]) and wp.isfinite(up[1])
    term = (not finite) or d2 > p.radius * p.radius or up[1] < 0.0
    n = episode_step[w] + 1
    trunc = (not term) and n >= p.max_steps
    terminated[w] = term
    truncated[w] = trunc
    for k in range(9):
        obs[w, k] = final_obs[w, k]
    episode_step[w] = n
    if term or trunc:
        reset_boat(p, w, key, body_q, body_qd, body_f_ext, wind)
        episode_step[w] = 0
        write_obs(obs, w, body_q[w], body_qd[w])


@wp.kernel
def pd_controller(obs: wp.array2d(dtype=float), kp: float, kd: float, kp_yaw: float, kd_yaw: float,
                  actions: wp.array2d(dtype=float)):
    """Station keeping: world force -kp r - kd v into the boat's bow / beam frame, yaw torque
    -kp_yaw psi - kd_yaw omega_y (normalised units: 1 = max_force, max_torque)."""
    w = wp.tid()
    fx = -kp * obs[w, 0] - kd * obs[w, 2]
    fz = -kp * obs[w, 1] - kd * obs[w, 3]
    c = obs[w, 4]
    s = obs[w, 5]
    actions[w, 0] = wp.clamp(fx * c - fz * s, -1.0, 1.0)  # bow h = (cos psi, -sin psi)
    actions[w, 1] = wp.clamp(fx * s + fz * c, -1.0, 1.0)  # beam = (sin psi, cos psi)
    actions[w, 2] = wp.clamp(-kp_yaw * wp.atan2(s, c) - kd_yaw * obs[w, 6], -1.0, 1.0)


class BoatWorlds:
    """W boats on W seas (see the module docstring). Outputs are device ``wp.array``s, valid
    until the next ``step``/``reset`` (they are rewritten in place).

    Args:
        num_worlds: W >= 1.
        device: Warp device.
        seed: seeds the seas (world w: seed * W + w) and the resets.
        dt: control step [s] (the solver substeps inside it as needed).
        max_steps: truncation length of an episode.
        wind_speed: of the Gerstner wind waves [m/s] (moderate sea: ~0.8 m significant height at 6).
        check_actions: read one flag back per step to refuse non-finite actions (a host sync).
    """

    def __init__(self, num_worlds: int = 64, device=None, seed: int = 0, dt: float = 1.0 / 30.0,
                 max_steps: int = 600, radius: float = 25.0, init_radius: float = 5.0, max_force: float = 2000.0,
                 max_torque: float = 2000.0, wind_force=(100.0, 400.0), action_cost: float = 0.01,
                 wind_speed: float = 6.0, check_actions: bool = True):
        if isinstance(num_worlds, bool) or not isinstance(num_worlds, (int, np.integer)):
            raise WarpwaterError(f"num_worlds must be an integer >= 1, got {num_worlds!r}")
        self.num_envs = check_int("num_worlds", num_worlds, 1, 1 << 20)
        self.device = resolve_device(device)
        self.seed = check_int("seed", seed, 0, 2**31 - 1)
        self.dt = float(check_positive("dt", dt))
        self.check_actions = bool(check_actions)
        p = BoatParams()
        p.max_force = float(check_positive("max_force", max_force))
        p.max_torque = float(check_positive("max_torque", max_torque))
        p.action_cost = float(check_positive("action_cost", action_cost, allow_zero=True))
        p.radius = float(check_positive("radius", radius))
        p.init_radius = float(check_positive("init_radius", init_radius, allow_zero=True))
        if p.init_radius >= p.radius:
            raise WarpwaterError(f"init_radius must be < radius ({p.radius:g} m), got {p.init_radius:g}")
        wind = check_positive("wind_force", wind_force, allow_zero=True)
        if wind.shape != (2,) or wind[0] > wind[1]:
            raise WarpwaterError(f"wind_force must be (min, max) [N] with min <= max, got {wind_force!r}")
        p.wind_min, p.wind_max = float(wind[0]), float(wind[1])
        p.max_steps = check_int("max_steps", max_steps, 1, 2**31 - 1)
        self.params = p
        self.wind_speed = float(check_positive("wind_speed", wind_speed))
        boat = BodySpec("box", density=DENSITY, half_extents=HALF_EXTENTS, samples_per_axis=(4, 2, 2),
                        linear_drag=0.1, quadratic_drag=0.05, angular_drag=1.0)
        w, dev = self.num_envs, self.device
        self.model = build_worlds([boat], w, dev)
        self.seas = WorldSeas.from_wind(w, seeds=self._sea_seeds(self.seed), wind_speed=self.wind_speed, count=8,
                                        steepness=0.5)
        self.solver = BodySolver(substeps=2)
        self.substeps = self.solver.substeps_for(self.model, self.dt)
        self.s0, self.s1 = self.model.state(), self.model.state()
        self.wind = wp.zeros(w, dtype=wp.vec3, device=dev)
        self.episode_step = wp.zeros(w, dtype=wp.int32, device=dev)
        self.obs = wp.zeros((w, OBS_SIZE), dtype=float, device=dev)
        self.final_obs = wp.zeros((w, OBS_SIZE), dtype=float, device=dev)
        self.reward = wp.zeros(w, dtype=float, device=dev)
        self.terminated = wp.zeros(w, dtype=wp.bool, device=dev)
        self.truncated = wp.zeros(w, dtype=wp.bool, device=dev)
        self._bad = wp.zeros(1, dtype=wp.int32, device=dev)
        self._actions = wp.zeros((w, ACTION_SIZE), dtype=float, device=dev)
        self.t = 0.0
        self._count = 0

    def _sea_seeds(self, seed: int) -> np.ndarray:
        return seed * self.num_envs + np.arange(self.num_envs)

    def _key(self) -> int:
        self._count += 1
        return int((self.seed * 1000003 + self._count * 7919) % (2**31 - 1))

    def reset(self, seed: int | None = None, options=None):
        """Reset every world (new seas too when ``seed`` is given); returns (obs, info)."""
        if seed is not None:
            self.seed = check_int("seed", seed, 0, 2**31 - 1)
            self._count = 0
            self.seas.reseed(np.arange(self.num_envs), self._sea_seeds(self.seed))
        self.t = 0.0
        s = self.s0
        wp.launch(reset_all, dim=self.num_envs, device=self.device,
                  inputs=[self.params, self._key(), s.body_q, s.body_qd, s.body_f_ext, self.wind, self.episode_step,
                          self.obs])
        return self.obs, {}

    def _device_actions(self, actions) -> wp.array:
        w = self.num_envs
        if isinstance(actions, wp.array):
            if actions.shape != (w, ACTION_SIZE) or actions.dtype != wp.float32:
                raise WarpwaterError(f"actions must be a float32 array of shape ({w}, {ACTION_SIZE}), got "
                                     f"{actions.dtype.__name__} {actions.shape}")
            if actions.device != self.device:
                raise WarpwaterError(f"actions live on {actions.device} but the environment on {self.device}")
            return actions
        arr = np.asarray(actions, dtype=np.float64)
        if arr.shape != (w, ACTION_SIZE):
            raise WarpwaterError(f"actions must have shape ({w}, {ACTION_SIZE}), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise WarpwaterError(f"actions must be finite, got {arr[~np.isfinite(arr)][:4].tolist()}")
        self._actions.assign(arr.astype(np.float32))
        return self._actions

    def step(self, actions):
        """Apply ``actions`` ((W, 3) wp.array float32 on the device, or host array), advance dt,
        and return (obs, reward, terminated, truncated, info) (device arrays; finished worlds reset)."""
        acts = self._device_actions(actions)
        s0 = self.s0
        if self.check_actions:
            self._bad.zero_()
        wp.launch(apply_actions, dim=self.num_envs, device=self.device,
                  inputs=[self.params, acts, self.wind, s0.body_q], outputs=[s0.body_f_ext, self._bad])
        if self.check_actions and int(self._bad.numpy()[0]):
            raise WarpwaterError("actions must be finite (NaN or infinity found in the device array)")
        self.solver.step(self.model, self.seas, s0, self.s1, self.dt, self.t)
        self.s0, self.s1 = self.s1, s0
        self.t += self.dt
        s = self.s0
        wp.launch(finish_step, dim=self.num_envs, device=self.device,
                  inputs=[self.params, self._key(), acts, s.body_q, s.body_qd, s.body_f_ext, self.wind,
                          self.episode_step],
                  outputs=[self.obs, self.final_obs, self.reward, self.terminated, self.truncated])
        return self.obs, self.reward, self.terminated, self.truncated, {"final_obs": self.final_obs}


def pd_actions(env: BoatWorlds, obs: wp.array, out: wp.array | None = None, kp=0.5, kd=1.5, kp_yaw=1.0,
               kd_yaw=1.0) -> wp.array:
    """The PD station-keeping controller's actions for ``obs`` (device arrays)."""
    out = out if out is not None else wp.zeros((env.num_envs, ACTION_SIZE), dtype=float, device=env.device)
    wp.launch(pd_controller, dim=env.num_envs, device=env.device,
              inputs=[obs, float(kp), float(kd), float(kp_yaw), float(kd_yaw)], outputs=[out])
    return out


def make_vector_env(num_worlds: int = 64, device=None, seed: int = 0, **options):
    """A ``gymnasium.vector.VectorEnv`` over :class:`BoatWorlds` (numpy outputs; needs gymnasium)."""
    import gymnasium
    from gymnasium.vector import AutoresetMode
    from gymnasium.vector.utils import batch_space

    class BoatWorldsVectorEnv(gymnasium.vector.VectorEnv):
        metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

        def __init__(self):
            self.env = BoatWorlds(num_worlds, device, seed, **options)
            self.num_envs = self.env.num_envs
            self.single_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (OBS_SIZE,), np.float32)
            self.single_action_space = gymnasium.spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
            self.observation_space = batch_space(self.single_observation_space, self.num_envs)
            self.action_space = batch_space(self.single_action_space, self.num_envs)

        def reset(self, *, seed=None, options=None):
            if seed is not None and not isinstance(seed, (int, np.integer)):
                raise WarpwaterError(f"seed must be one integer for all worlds, got {seed!r}")
            obs, info = self.env.reset(seed=seed)
            return obs.numpy().copy(), info

        def step(self, actions):
            obs, rew, term, trunc, info = self.env.step(np.asarray(actions, dtype=np.float32))
            done = term.numpy() | trunc.numpy()
            info = {"final_obs": info["final_obs"].numpy().copy(), "_final_obs": done}
            return obs.numpy().copy(), rew.numpy().copy(), term.numpy().copy(), trunc.numpy().copy(), info

    return BoatWorldsVectorEnv()


def run(env: BoatWorlds, steps: int, controller: bool):
    """Mean station distance over all worlds and steps [m], and world steps per second."""
    obs, _ = env.reset(seed=env.seed)
    actions = wp.zeros((env.num_envs, ACTION_SIZE), dtype=float, device=env.device)
    total = wp.zeros(1, dtype=float, device=env.device)
    wp.synchronize_device(env.device)
    t0 = time.perf_counter()
    for _ in range(steps):
        if controller:
            pd_actions(env, obs, actions)
        obs, _, _, _, info = env.step(actions)
        wp.launch(accumulate_distance, dim=env.num_envs, device=env.device, inputs=[info["final_obs"]],
                  outputs=[total])
    wp.synchronize_device(env.device)
    elapsed = time.perf_counter() - t0
    return float(total.numpy()[0]) / (steps * env.num_envs), steps / elapsed


@wp.kernel
def accumulate_distance(obs: wp.array2d(dtype=float), total: wp.array(dtype=float)):
    w = wp.tid()
    wp.atomic_add(total, 0, wp.sqrt(obs[w, 0] * obs[w, 0] + obs[w, 1] * obs[w, 1]))


def main(argv=None):
    parser = argparse.ArgumentParser(description="W boats kept on station in W Gerstner seas (batched worlds)")
    parser.add_argument("--device", default=None)
    parser.add_argument("--worlds", type=int, default=64)
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        steps = check_int("--steps", args.steps, 1)
        env = BoatWorlds(args.worlds, args.device, args.seed, check_actions=False)
    except WarpwaterError as exc:
        parser.exit(2, f"boat_worlds: {exc}\n")
    pd_err, pd_rate = run(env, steps, True)
    zero_err, zero_rate = run(env, steps, False)
    print(f"{env.num_envs} worlds on {env.device}, {steps} steps of {env.dt:.4g} s ({env.substeps} substeps each)")
    print(f"mean station error: PD controller {pd_err:.3f} m, zero action {zero_err:.3f} m")
    print(f"steps/s: {pd_rate:.1f} (PD), {zero_rate:.1f} (zero); world-steps/s {pd_rate * env.num_envs:.0f}")
    if not pd_err < 0.5 * zero_err:
        raise SystemExit("the PD controller did not beat drifting by 2x")
    return pd_err, zero_err


if __name__ == "__main__":
    main()

__all__ = ["BoatWorlds", "make_vector_env", "pd_actions"]
