"""W independent seas, one per world of a batched simulation (``bodies.worlds``).

:class:`WorldSeas` holds W child wave models of one class (:class:`SineWaves`,
:class:`GerstnerWaves` or :class:`FlatWater`; each its own wave set, e.g. its own seed) and
gives kernels one struct, ``Params = {worlds: array of the child's Params}``, so that a kernel
thread of world w samples

    sample_world(p, w, xz, t) = child.sample(p.worlds[w], xz, t),

the child's own ``sample`` on the child's own parameters: world w is the child model.

Layout: the per-wave rows of every world lie in one device array, world w at rows
[w N, (w + 1) N) (N waves, the same for every world); each child struct's ``waves`` is a view of
its slice. Time: one anchor t0 for all worlds, :func:`~warpwater.waves.base.split_time` of t as
for any model, and re-anchoring rewrites the phase column of all W N rows at once,
phi' = anchored_phase(phi, omega, t0) elementwise in float64 (the child's own formula on the
same numbers), then one upload. So the device rows of world w equal those the child alone
would hold at the same t, bit for bit, and a kernel sampling world w computes exactly what it
computes on the child alone.

Resets: :meth:`WorldSeas.set_worlds` replaces some worlds' models in place (same class and wave
count; device arrays keep their addresses, so captured CUDA graphs stay valid);
:meth:`WorldSeas.reseed` rebuilds some worlds from the factory of :meth:`WorldSeas.from_wind`.
"""

import functools

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, resolve_device
from .base import TIME_WINDOW, WAVE_OUTPUTS, WaveEvaluation, WaveSample, anchored_phase, split_time, wave_jacobian, \
    wave_normal
from .flat import FlatWater
from .gerstner import GerstnerWave, GerstnerWaves
from .sines import SineWave, SineWaves

wp.set_module_options(KERNEL_OPTIONS)

ROW_TYPES = {SineWaves: SineWave, GerstnerWaves: GerstnerWave, FlatWater: None}
"""Child classes a :class:`WorldSeas` accepts -> their per-wave row struct (None: no waves)."""

MAX_WORLDS = 1 << 20


@functools.cache
def world_types(child_type: type):
    """(Params struct {worlds: wp.array(dtype=child Params), count: int}, ``sample_world`` func)
    for one child wave model class."""
    child_params, child_sample = child_type.Params, child_type.sample
    name = f"Worlds_{child_type.__name__}"
    Worlds = type(name, (), {"__annotations__": {"worlds": wp.array(dtype=child_params), "count": int}})
    Worlds.__module__ = __name__
    Worlds = wp.struct(Worlds)

    def sample_world(p: Worlds, w: int, xz: wp.vec2, t: float) -> WaveSample:
        return child_sample(p.worlds[w], xz, t)

    sample_world.__name__ = sample_world.__qualname__ = f"sample_world_{child_type.__name__}"
    return Worlds, wp.func(sample_world)


@functools.cache
def eval_worlds_kernel(child_type: type):
    """Kernel: displacement, normal, velocity and Jacobian of world ``world[i]`` at ``rest_xz[i]``."""
    Worlds, sample_world = world_types(child_type)

    def eval_world_points(
        params: Worlds,
        rest_xz: wp.array(dtype=wp.vec2),
        world: wp.array(dtype=wp.int32),
        t: float,
        out_displacement: wp.array(dtype=wp.vec3),
        out_normal: wp.array(dtype=wp.vec3),
        out_velocity: wp.array(dtype=wp.vec3),
        out_jacobian: wp.array(dtype=float),
    ):
        i = wp.tid()
        s = sample_world(params, world[i], rest_xz[i], t)
        out_displacement[i] = s.displacement
        out_normal[i] = wave_normal(s)
        out_velocity[i] = s.velocity
        out_jacobian[i] = wave_jacobian(s)

    return wp.kernel(eval_world_points, module="unique", module_options=KERNEL_OPTIONS)


def _check_seas(name: str, seas, child_type=None, count=None) -> list:
    if isinstance(seas, (str, bytes)) or not hasattr(seas, "__iter__"):
        raise WarpwaterError(f"{name} must be a list of wave models, got {type(seas).__name__}")
    seas = list(seas)
    for i, m in enumerate(seas):
        kind = child_type or type(seas[0])
        if type(m) not in ROW_TYPES or type(m) is not kind:
            allowed = kind.__name__ if kind in ROW_TYPES else "SineWaves, GerstnerWaves or FlatWater"
            raise WarpwaterError(f"{name}[{i}] must be a {allowed} (every world of one class), got {type(m).__name__}")
        n = len(m.waves) if ROW_TYPES[kind] is not None else 0
        count = n if count is None else count
        if n != count:
            raise WarpwaterError(f"{name}[{i}] has {n} waves but the worlds have {count} each (one layout)")
    return seas


class WorldSeas:
    """W wave models of one class, sampled per world in one launch (see the module docstring).

    Args:
        seas: list of W >= 1 models, all :class:`SineWaves`, all :class:`GerstnerWaves` (each
            with the same number of waves) or all :class:`FlatWater`.
    """

    def __init__(self, seas):
        seas = _check_seas("seas", seas)
        if not seas:
            raise WarpwaterError("seas must hold at least one wave model (world_count >= 1), got an empty list")
        check_int("world_count", len(seas), 1, MAX_WORLDS)
        self.child_type = type(seas[0])
        self.row_type = ROW_TYPES[self.child_type]
        self.wave_count = len(seas[0].waves) if self.row_type is not None else 0
        self.seas = seas
        self.Params, self.sample_world = world_types(self.child_type)
        self._factory = None
        self._time_anchor = 0.0
        self._params_cache: dict[str, object] = {}
        self._devices: dict[str, dict] = {}
        if self.row_type is not None:
            rows = [m.waves.rows(self.row_type, 0.0) for m in seas]
            self._rows = np.concatenate(rows)
            self._phase = np.concatenate([m.waves.phase for m in seas])
            self._omega = np.concatenate([m.waves.angular_frequency for m in seas])

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_wind(cls, world_count: int, seeds=None, **wind) -> "WorldSeas":
        """W Gerstner seas :meth:`GerstnerWaves.from_wind(seed=seeds[w], **wind) <GerstnerWaves.from_wind>`;
        ``seeds`` default 0..W-1. :meth:`reseed` reuses ``wind``."""
        world_count = check_int("world_count", world_count, 1, MAX_WORLDS)
        if "seed" in wind:
            raise WarpwaterError("from_wind takes seeds (one per world), not seed")
        seeds = cls._seeds(seeds, world_count, "seeds")
        seas = cls([GerstnerWaves.from_wind(seed=int(s), **wind) for s in seeds])
        seas._factory = lambda seed: GerstnerWaves.from_wind(seed=int(seed), **wind)
        return seas

    @staticmethod
    def _seeds(seeds, count: int, name: str) -> np.ndarray:
        if seeds is None:
            return np.arange(count)
        arr = np.asarray(seeds)
        if arr.shape != (count,) or not np.issubdtype(arr.dtype, np.integer) or (arr < 0).any():
            raise WarpwaterError(f"{name} must be {count} non-negative integers (one per world), got {seeds!r}")
        return arr

    @property
    def world_count(self) -> int:
        return len(self.seas)

    def world(self, w: int):
        """The child model of world ``w`` (use it alone for the same sea)."""
        return self.seas[check_int("w", w, 0, self.world_count - 1)]

    # -- time (as WaveModel) --------------------------------------------------------------------
    @property
    def time_anchor(self) -> float:
        return self._time_anchor

    def kernel_time(self, t: float, device=None) -> float:
        """tau = t - t0 after re-anchoring every world at t0 (:meth:`WaveModel.kernel_time`)."""
        t0, tau = split_time(t)
        self.set_time_anchor(t0)
        return tau

    def set_time_anchor(self, t0: float) -> None:
        """Re-anchor all worlds' phases at ``t0``: one float64 pass over the W N rows, one upload
        per cached device (refused during a CUDA graph capture, as for any model)."""
        t0 = float(t0)
        if t0 == self._time_anchor:
            return
        if self.row_type is not None:
            for key in self._devices:
                if wp.get_device(key).is_capturing:
                    raise WarpwaterError(
                        f"t moves the world seas' time anchor from {self._time_anchor:g} s to {t0:g} s during a "
                        f"CUDA graph capture on {key}; capture at a time t in [{t0:g}, {t0 + TIME_WINDOW:g}) after "
                        "one step outside the capture")
        self._time_anchor = t0
        self._upload()

    def _anchored_rows(self) -> np.ndarray:
        rows = self._rows.copy()
        rows["phase"] = anchored_phase(self._phase, self._omega, self._time_anchor)
        return rows

    def _upload(self) -> None:
        if self.row_type is None or not self._devices:
            return
        host = wp.array(self._anchored_rows(), dtype=self.row_type, device="cpu")
        for dev in self._devices.values():
            wp.copy(dev["rows"], host)

    # -- device parameters -------------------------------------------------------------------
    def params(self, device=None):
        """The ``Params`` struct ({worlds, count}) on ``device`` (built once per device)."""
        device = resolve_device(device)
        key = str(device)
        if key not in self._params_cache:
            rows = None
            if self.row_type is not None:
                rows = wp.array(self._anchored_rows(), dtype=self.row_type, device=device)
            self._devices[key] = {"rows": rows, "device": device}
            structs = [self._child_struct(w, m, key) for w, m in enumerate(self.seas)]
            p = self.Params()
            p.worlds = wp.array(structs, dtype=self.child_type.Params, device=device)
            p.count = self.world_count
            self._devices[key]["structs"] = structs
            self._params_cache[key] = p
        return self._params_cache[key]

    def _child_struct(self, w: int, model, key: str):
        dev = self._devices[key]
        if self.row_type is None:
            return model._make_params(dev["device"])
        n = self.wave_count
        return model._make_params(dev["device"], rows=dev["rows"][w * n:(w + 1) * n])

    def update(self, t: float, device=None) -> None:
        """Nothing to bring up to date: every child is analytic (its ``update`` is a no-op)."""

    def require(self, outputs) -> "WorldSeas":
        """Analytic children compute every output of ``WAVE_OUTPUTS`` in ``sample``."""
        return self

    @property
    def required_outputs(self) -> frozenset:
        return frozenset(WAVE_OUTPUTS)

    # -- per-world replacement -------------------------------------------------------------------
    def _indices(self, worlds, name: str = "worlds") -> np.ndarray:
        arr = np.atleast_1d(np.asarray(worlds))
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)) \
                or ((arr < 0) | (arr >= self.world_count)).any() or len(set(arr.tolist())) != arr.size:
            raise WarpwaterError(
                f"{name} must be distinct world indices in [0, {self.world_count - 1}], got {worlds!r}")
        return arr.astype(np.int64)

    def set_worlds(self, worlds, models) -> None:
        """Replace the seas of ``worlds`` (indices) by ``models`` (same class and wave count as the
        others), in place on every cached device, at the current time anchor."""
        idx = self._indices(worlds)
        models = _check_seas("models", models, self.child_type, self.wave_count if self.row_type else None)
        if len(models) != idx.size:
            raise WarpwaterError(f"models must hold one model per world index ({idx.size}), got {len(models)}")
        n = self.wave_count
        for w, m in zip(idx.tolist(), models):
            self.seas[w] = m
            if self.row_type is not None:
                sl = slice(w * n, (w + 1) * n)
                self._rows[sl] = m.waves.rows(self.row_type, 0.0)
                self._phase[sl] = m.waves.phase
                self._omega[sl] = m.waves.angular_frequency
        self._upload()
        for key, dev in self._devices.items():
            worlds_array = self._params_cache[key].worlds
            for w in idx.tolist():
                dev["structs"][w] = self._child_struct(w, self.seas[w], key)
            if idx.size > 16:  # many worlds: one upload of every struct
                wp.copy(worlds_array, wp.array(dev["structs"], dtype=self.child_type.Params, device="cpu"))
                continue
            for w in idx.tolist():
                wp.copy(worlds_array, wp.array([dev["structs"][w]], dtype=self.child_type.Params, device="cpu"),
                        dest_offset=w, count=1)

    def set_world(self, w: int, model) -> None:
        """:meth:`set_worlds` for one world."""
        self.set_worlds([check_int("w", w, 0, self.world_count - 1)], [model])

    def reseed(self, worlds, seeds) -> None:
        """New seas for ``worlds`` from the :meth:`from_wind` factory with ``seeds`` (one each)."""
        if self._factory is None:
            raise WarpwaterError("reseed needs WorldSeas made by WorldSeas.from_wind; use set_worlds otherwise")
        idx = self._indices(worlds)
        seeds = self._seeds(seeds, idx.size, "seeds")
        self.set_worlds(idx, [self._factory(s) for s in seeds.tolist()])

    # -- evaluation ----------------------------------------------------------------------------
    def evaluate(self, rest_xz, world, t: float = 0.0, device=None, out: "WaveEvaluation | None" = None):
        """Sample world ``world[i]`` at rest point ``rest_xz[i]`` [m] (device arrays, like
        :meth:`WaveModel.evaluate`); ``world`` int array of shape (N,)."""
        device = resolve_device(device)
        xz = check_finite("rest_xz", rest_xz)
        if xz.ndim != 2 or xz.shape[1] != 2:
            raise WarpwaterError(f"rest_xz must have shape (N, 2), got {xz.shape}")
        wi = np.asarray(world)
        if wi.shape != (xz.shape[0],) or not np.issubdtype(wi.dtype, np.integer) \
                or ((wi < 0) | (wi >= self.world_count)).any():
            raise WarpwaterError(f"world must be {xz.shape[0]} world indices in [0, {self.world_count - 1}]")
        n = xz.shape[0]
        out = out or WaveEvaluation(n, device)
        tau = self.kernel_time(t, device)
        wp.launch(eval_worlds_kernel(self.child_type), dim=n, device=device,
                  inputs=[self.params(device), wp.array(xz.astype(np.float32), dtype=wp.vec2, device=device),
                          wp.array(wi.astype(np.int32), dtype=wp.int32, device=device), tau],
                  outputs=[out.displacement, out.normal, out.velocity, out.jacobian])
        return out

    def __repr__(self):
        return f"WorldSeas({self.world_count} x {self.child_type.__name__})"


__all__ = ["ROW_TYPES", "WorldSeas", "world_types"]
