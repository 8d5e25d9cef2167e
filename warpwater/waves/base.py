"""The wave-model contract, and the kernels every model shares.

A wave model is a parameter ``@wp.struct`` (``Model.Params``) plus one ``@wp.func``
``Model.sample(params, xz, t) -> WaveSample``. ``WaveSample`` holds, at the rest point
x0 = (x, z) of the still surface and time t:

* ``displacement`` d(x0, t) [m]: the surface point is P = (x, 0, z) + d;
* ``ddx``, ``ddz``: the partial derivatives of d with respect to x and z (dimensionless),
  so the surface tangents are T_x = (1, 0, 0) + ddx and T_z = (0, 0, 1) + ddz;
* ``velocity`` dP/dt [m/s] at fixed x0 (for Gerstner waves the orbital particle velocity,
  for height fields the vertical surface speed).

From these, :func:`wave_normal` gives the exact unit normal N = normalize(T_z x T_x)
(eq. 7-9 of the survey when d is vertical only) and :func:`wave_jacobian` the determinant
of the horizontal map x0 -> x0 + (d_x, d_z); J <= 0 means the surface folds over itself.
Because tangents add, models combine by summing samples (:class:`LayeredWaves`).

Meshing (``warpwater.surface``), rendering and buoyancy all launch kernels built by the
factories below around ``Model.sample``, so every consumer evaluates the same function.

Time: kernels compute in float32, whose spacing at t = 1e9 s is 64 s. No kernel is handed an
absolute time: every launch passes ``model.kernel_time(t, device)``, the local time
tau = t - t0 in [0, W) of :func:`split_time` (anchor t0 = floor(t / W) W, W = ``TIME_WINDOW``),
after the model has re-anchored its phases in float64 on the host (phi_i' = phi_i - omega_i t0,
reduced to (-pi, pi]) in its device arrays, in place. See :meth:`WaveModel.kernel_time` for the
error bound.
"""

import functools
import math
from typing import ClassVar

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, check_int, check_names, check_positive, resolve_device

wp.set_module_options(KERNEL_OPTIONS)


@wp.struct
class WaveSample:
    """Displacement, its horizontal derivatives and velocity at one rest point."""

    displacement: wp.vec3
    ddx: wp.vec3
    ddz: wp.vec3
    velocity: wp.vec3


@wp.func
def wave_sample_zero() -> WaveSample:
    s = WaveSample()
    s.displacement = wp.vec3(0.0)
    s.ddx = wp.vec3(0.0)
    s.ddz = wp.vec3(0.0)
    s.velocity = wp.vec3(0.0)
    return s


@wp.func
def wave_sample_add(a: WaveSample, b: WaveSample) -> WaveSample:
    """Superpose two wave fields: displacements, derivatives and velocities add."""
    s = WaveSample()
    s.displacement = a.displacement + b.displacement
    s.ddx = a.ddx + b.ddx
    s.ddz = a.ddz + b.ddz
    s.velocity = a.velocity + b.velocity
    return s


@wp.func
def wave_normal(s: WaveSample) -> wp.vec3:
    """Unit normal N = normalize(T_z x T_x), T_x = (1,0,0) + dd/dx, T_z = (0,0,1) + dd/dz.

    At a cusp (J = 0 and vanishing slope) the cross product is zero; +Y is returned there
    instead of NaN.
    """
    tx = wp.vec3(1.0, 0.0, 0.0) + s.ddx
    tz = wp.vec3(0.0, 0.0, 1.0) + s.ddz
    n = wp.cross(tz, tx)
    length = wp.length(n)
    if length < 1.0e-12:
        return wp.vec3(0.0, 1.0, 0.0)
    return n / length


@wp.func
def wave_jacobian(s: WaveSample) -> float:
    """det of d(x + d_x, z + d_z)/d(x, z) = (1 + dd_x/dx)(1 + dd_z/dz) - (dd_x/dz)(dd_z/dx)."""
    return (1.0 + s.ddx[0]) * (1.0 + s.ddz[2]) - s.ddz[0] * s.ddx[2]


# --------------------------------------------------------------------------------------------
# kernel factories: one compiled kernel per (model Params, sample) pair


@functools.cache
def eval_points_kernel(params_type, sample_func):
    """Kernel writing displacement, normal, velocity and Jacobian at arbitrary rest points."""

    def eval_points(
        params: params_type,
        rest_xz: wp.array(dtype=wp.vec2),
        t: float,
        out_displacement: wp.array(dtype=wp.vec3),
        out_normal: wp.array(dtype=wp.vec3),
        out_velocity: wp.array(dtype=wp.vec3),
        out_jacobian: wp.array(dtype=float),
    ):
        i = wp.tid()
        s = sample_func(params, rest_xz[i], t)
        out_displacement[i] = s.displacement
        out_normal[i] = wave_normal(s)
        out_velocity[i] = s.velocity
        out_jacobian[i] = wave_jacobian(s)

    return wp.kernel(eval_points, module="unique", module_options=KERNEL_OPTIONS)


@functools.cache
def min_jacobian_kernel(params_type, sample_func):
    """Kernel folding the minimum Jacobian over a regular grid into ``out[0]`` (atomic min)."""

    def min_jacobian(
        params: params_type,
        origin: wp.vec2,
        spacing: wp.vec2,
        nx: int,
        t: float,
        out: wp.array(dtype=float),
    ):
        i = wp.tid()
        xz = origin + wp.vec2(float(i % nx) * spacing[0], float(i // nx) * spacing[1])
        wp.atomic_min(out, 0, wave_jacobian(sample_func(params, xz, t)))

    return wp.kernel(min_jacobian, module="unique", module_options=KERNEL_OPTIONS)


class WaveEvaluation:
    """Device arrays of one :meth:`WaveModel.evaluate` call (length = number of points)."""

    def __init__(self, count: int, device):
        self.displacement = wp.empty(count, dtype=wp.vec3, device=device)
        """Displacement d [m], shape (N,), vec3."""
        self.normal = wp.empty(count, dtype=wp.vec3, device=device)
        """Unit surface normal, shape (N,), vec3."""
        self.velocity = wp.empty(count, dtype=wp.vec3, device=device)
        """Surface point velocity dP/dt [m/s], shape (N,), vec3."""
        self.jacobian = wp.empty(count, dtype=float, device=device)
        """Determinant of the horizontal map, shape (N,), float (1 for height fields)."""

    def numpy(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k).numpy() for k in ("displacement", "normal", "velocity", "jacobian")}


# --------------------------------------------------------------------------------------------
# time: a float64 anchor on the host, a small float32 local time in the kernels

TIME_WINDOW = 8.0
"""W [s], a power of two: the local time tau = t - t0 handed to kernels lies in [0, W). The
time part of a wave's float32 phase, omega tau <= omega W, then rounds like the space part k x at
|x| = W c (c = omega / k the phase speed: 100 m for a 100 m swell, 3 m for a 10 cm ripple), so at
any t a wave is as accurate as float32 positions allow. The host re-anchors the phases once per
W of animation (~0.2 ms on a CPU for 64 waves: a small array rewritten in place)."""


def split_time(t: float) -> tuple[float, float]:
    """(t0, tau) with t = t0 + tau exactly in float64: t0 = floor(t / W) W, tau in [0, W).

    W is a power of two, so t / W, the floor and t0 are exact and so is t - t0 (for any finite t
    below 2^53 W ~ 7e16 s; beyond, tau = 0). The split depends on t only, never on history, so
    every consumer of a model at the same t sees the same anchor and bit-identical results."""
    t = float(t)
    if not math.isfinite(t):
        raise WarpwaterError(f"t must be a finite time [s], got {t!r}")
    t0 = math.floor(t / TIME_WINDOW) * TIME_WINDOW
    return t0, t - t0


def anchored_phase(phase, omega, t0: float) -> np.ndarray:
    """phi - omega t0 reduced to (-pi, pi] in float64 (``atan2(sin x, cos x)``: the exact argument
    reduction of the float64 sine, so the only error is the rounding of omega t0 itself,
    ~2^-53 omega |t0|, the same as a float64 evaluation of omega t)."""
    x = np.asarray(phase, dtype=np.float64) - np.asarray(omega, dtype=np.float64) * float(t0)
    return np.arctan2(np.sin(x), np.cos(x))


# --------------------------------------------------------------------------------------------
# model base class and registry

WAVE_OUTPUTS = ("displacement", "normal", "velocity", "foam")
"""What a wave model's ``update(t)`` can bring up to date: the displacement d, the normal (the
derivatives dd/dx, dd/dz of ``WaveSample``), the velocity dd/dt and the foam map (models with
``has_foam``). A consumer declares what it reads with :meth:`WaveModel.require`."""


def check_wave_outputs(name: str, outputs) -> frozenset:
    """``outputs`` (a name or an iterable of names of WAVE_OUTPUTS) as a frozenset, or a clear error."""
    return check_names(name, outputs, WAVE_OUTPUTS, "wave output")


MODEL_REGISTRY: "dict[str, type[WaveModel]]" = {}


def register_model(name: str):
    """Class decorator: make ``name`` a value of the USD token ``warpwater:model``."""

    def wrap(cls):
        cls.model_name = name
        MODEL_REGISTRY[name] = cls
        return cls

    return wrap


BUILTIN_MODEL_MODULES = ("warpwater.flow",)
"""Modules past ``waves`` in the data flow that register a built-in model ("flow"); imported on
the first registry look-up, so every entry point (``from warpwater.io import ...`` included) sees
the whole registry."""


def registered_models() -> "dict[str, type[WaveModel]]":
    """The model registry with every built-in model in it (name -> class)."""
    import importlib

    for module in BUILTIN_MODEL_MODULES:
        importlib.import_module(module)
    return MODEL_REGISTRY


def model_class(name: str) -> "type[WaveModel]":
    """The model class registered under ``name``, or a clear error listing the known names."""
    models = registered_models()
    try:
        return models[name]
    except KeyError:
        raise WarpwaterError(
            f"unknown wave model {name!r}; known models: {', '.join(sorted(models))}"
        ) from None


def reject_unknown(model: str, leftover: dict, allowed) -> None:
    """Raise for attributes a model did not read (typos), listing the accepted names."""
    if leftover:
        raise WarpwaterError(
            f"{model} water model: unknown attributes {sorted('warpwater:' + k for k in leftover)}; "
            f"allowed: {', '.join(allowed)}")


class WaveModel:
    """Base class: host-side parameters, their device struct, and evaluation helpers.

    Subclasses set ``Params`` (a ``@wp.struct``) and ``sample`` (a ``@wp.func``), implement
    :meth:`_make_params` (fill the struct on a device, for the current :attr:`time_anchor`) and
    the USD attribute round trip (:meth:`to_attributes` / :meth:`from_attributes`). A model whose
    ``sample`` reads t also implements :meth:`_reanchor`.
    """

    model_name: ClassVar[str] = ""
    Params: ClassVar[type]
    sample: ClassVar[wp.Function]

    def __init__(self):
        self._params_cache: dict[str, object] = {}
        self._time_anchor = 0.0

    # -- time ----------------------------------------------------------------------------------
    @property
    def time_anchor(self) -> float:
        """t0 [s] the device phases are anchored at (``sample(params, xz, tau)`` is the field at t0 + tau)."""
        return getattr(self, "_time_anchor", 0.0)

    def kernel_time(self, t: float, device=None) -> float:
        """The time to pass to ``sample`` in a kernel for absolute time ``t`` [s] (float64).

        Splits t = t0 + tau (:func:`split_time`), re-anchors the model at t0 if it is not there
        (host float64, device arrays rewritten in place: cached ``params`` structs stay valid)
        and returns tau in [0, W), W = ``TIME_WINDOW`` = 8 s. Every launch that samples a model
        must take its time from here, right before the launch. The anchor belongs to the model:
        every cached device moves with it (``device`` is accepted for symmetry with ``params``).

        Error bound (u = 2^-24, float32): each wave's kernel phase
        theta = k D . x - omega tau + phi' differs from the float64 theta = k D . x - omega t + phi by

            |d theta| <= 2^-53 omega |t|  +  4 u (k (|x| + |z|) + omega W + 2 pi)

        (host rounding of omega t0, as in any float64 evaluation; float32 rounding of phi', tau and
        the kernel's sum). Only the first term grows with t: 2.8e-7 rad for a 10 m wave (omega =
        2.5 rad/s) at t = 1e9 s; the second is the small-t float32 error (6.2e-6 rad for that wave
        near the origin, + 1.5e-7 rad per metre of |x| + |z|). The flow model's cycle phase t / T obeys
        the same bound with omega = 2 pi / T and k = 0 (docs/flow.md).
        """
        t0, tau = split_time(t)
        self.set_time_anchor(t0)
        return tau

    def set_time_anchor(self, t0: float) -> None:
        """Re-anchor the device phases at ``t0`` (a multiple of ``TIME_WINDOW``) if not there already."""
        t0 = float(t0)
        if t0 != self.time_anchor:
            uploads = type(self)._reanchor is not WaveModel._reanchor
            for key in getattr(self, "_params_cache", {}) if uploads else ():
                if wp.get_device(key).is_capturing:
                    raise WarpwaterError(
                        f"t moves the wave phases' time anchor from {self.time_anchor:g} s to {t0:g} s during a "
                        f"CUDA graph capture on {key} (the phases are re-uploaded then); capture at a time t in "
                        f"[{t0:g}, {t0 + TIME_WINDOW:g}) after one step outside the capture")
            self._time_anchor = t0
            self._reanchor(t0)

    def _reanchor(self, t0: float) -> None:
        """Rewrite, in place on every cached device, the device state that depends on the anchor
        t0. The default does nothing: right for models whose ``sample`` ignores t (flat water,
        the spectral ocean, which evolves its modes in :meth:`update`)."""

    # -- device parameters -------------------------------------------------------------------
    def params(self, device=None):
        """The ``Params`` struct with its arrays on ``device`` (built once per device)."""
        device = resolve_device(device)
        key = str(device)
        if key not in self._params_cache:
            self._params_cache[key] = self._make_params(device)
        return self._params_cache[key]

    def _make_params(self, device):
        raise NotImplementedError

    has_foam: ClassVar[bool] = False
    """True for models that carry a foam coverage map (the spectral ocean)."""

    def foam_at(self, rest_xz, out=None):
        """Foam coverage in [0, 1] at rest points (device array); only where ``has_foam``."""
        raise WarpwaterError(f"{type(self).__name__} has no foam")

    def update(self, t: float, device=None) -> None:
        """Bring time-dependent device state to time ``t`` before sampling (a no-op for analytic
        models; a spectral ocean runs its inverse FFTs here, only for :attr:`required_outputs`).
        Surfaces, renderers and bodies call it once per frame."""

    # -- history: what a frame at t depends on besides t ----------------------------------------
    def history_steps(self, dt: float) -> int | None:
        """How many updates before one at t (each ``dt`` [s] after the last) change what the update
        at t computes: 0 for a model that is a function of t alone (the default: every analytic
        model), h for one whose state forgets in h steps (the spectral ocean's decaying foam), None
        for one whose state never forgets (the dynamic-wave layer). A frame-parallel job replays
        updates at t - h dt .. t - dt before t (after :meth:`reset_history` where the replay
        starts at the job's first frame) and gets the serial job's values bit for bit."""
        return 0

    def reset_history(self) -> None:
        """Forget the state carried from earlier updates: the next update is computed as a first
        one (a no-op for models without history)."""

    # -- outputs: what update(t) computes ------------------------------------------------------
    def require(self, outputs) -> "WaveModel":
        """Declare that a consumer reads ``outputs`` (names of ``WAVE_OUTPUTS``) of this model:
        from now on :meth:`update` computes the union of every consumer's request. A model that
        nothing was required of computes everything. Surfaces require what their ``outputs``
        need, :func:`warpwater.simulate` what the floating bodies read. Returns the model.

        Outputs that are not required are not refreshed by ``update``: ``sample`` returns their
        values of the last update that computed them (always finite)."""
        new = check_wave_outputs("outputs", outputs)
        old = getattr(self, "_required", None)
        self._required = new if old is None else old | new
        return self

    @property
    def required_outputs(self) -> frozenset:
        """The outputs :meth:`update` computes: those required so far, or all of ``WAVE_OUTPUTS``
        when nothing was required."""
        req = getattr(self, "_required", None)
        return frozenset(WAVE_OUTPUTS) if req is None else req

    # -- attributes (USD schema) -------------------------------------------------------------
    def to_attributes(self) -> dict[str, object]:
        """Parameters as ``warpwater:`` attribute values (name without the namespace)."""
        raise NotImplementedError

    @classmethod
    def from_attributes(cls, attrs: dict[str, object]) -> "WaveModel":
        raise NotImplementedError

    # -- evaluation ----------------------------------------------------------------------------
    def evaluate(self, rest_xz, t: float = 0.0, device=None, out: "WaveEvaluation | None" = None) -> WaveEvaluation:
        """Evaluate the model at rest points ``rest_xz`` [m] ((N, 2) array or wp.array(vec2)).

        Returns device arrays (:class:`WaveEvaluation`); nothing is read back to the host.
        """
        device = resolve_device(device)
        if not isinstance(rest_xz, wp.array):
            arr = check_finite("rest_xz", rest_xz)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise WarpwaterError(f"rest_xz must have shape (N, 2), got {arr.shape}")
            rest_xz = wp.array(arr.astype(np.float32), dtype=wp.vec2, device=device)
        n = rest_xz.shape[0]
        out = out or WaveEvaluation(n, device)
        kernel = eval_points_kernel(self.Params, self.sample)
        tau = self.kernel_time(t, device)
        wp.launch(kernel, dim=n, device=device,
                  inputs=[self.params(device), rest_xz, tau],
                  outputs=[out.displacement, out.normal, out.velocity, out.jacobian])
        return out

    def min_jacobian(self, size=(100.0, 100.0), resolution=(256, 256), t: float = 0.0,
                     center=(0.0, 0.0), device=None) -> float:
        """Minimum of the horizontal-map Jacobian J over a regular grid (1 = no compression,
        <= 0 = folded). ``size`` [m] and ``resolution`` (points per side) define the grid."""
        device = resolve_device(device)
        size = check_positive("size", size)
        nx = check_int("resolution[0]", resolution[0], 2)
        nz = check_int("resolution[1]", resolution[1], 2)
        center = check_finite("center", center)
        spacing = wp.vec2(float(size[0]) / (nx - 1), float(size[1]) / (nz - 1))
        origin = wp.vec2(float(center[0] - size[0] / 2), float(center[1] - size[1] / 2))
        out = wp.full(1, 1.0e30, dtype=float, device=device)
        kernel = min_jacobian_kernel(self.Params, self.sample)
        tau = self.kernel_time(t, device)
        wp.launch(kernel, dim=nx * nz, device=device,
                  inputs=[self.params(device), origin, spacing, nx, tau, out])
        return float(out.numpy()[0])

    def __repr__(self):
        return f"{type(self).__name__}({self.to_attributes()!r})"


# --------------------------------------------------------------------------------------------
# superposition of models


@functools.cache
def _layered_types(layer_types: tuple[type, ...]):
    """Build (Params struct, sample func) summing the samples of ``layer_types`` in order."""
    if len(layer_types) == 1:
        return layer_types[0].Params, layer_types[0].sample
    head_params, head_sample = layer_types[0].Params, layer_types[0].sample
    tail_params, tail_sample = _layered_types(layer_types[1:])

    key = "_".join(t.__name__ for t in layer_types)
    Layered = type(f"Layered_{key}", (), {"__annotations__": {"head": head_params, "tail": tail_params}})
    Layered.__module__ = __name__
    Layered = wp.struct(Layered)

    def layered_sample(p: Layered, xz: wp.vec2, t: float) -> WaveSample:
        return wave_sample_add(head_sample(p.head, xz, t), tail_sample(p.tail, xz, t))

    layered_sample.__name__ = f"layered_sample_{key}"
    layered_sample.__qualname__ = layered_sample.__name__
    return Layered, wp.func(layered_sample)


class LayeredWaves(WaveModel):
    """Superposition of wave models: d = sum d_i, tangents add, so the normal stays exact.

    Typical use: swell from :class:`GerstnerWaves` plus fBm detail from :class:`SineWaves`.
    In USD: ``warpwater:model = "layered"``, ``warpwater:layers = [names...]`` and each layer's
    attributes under ``warpwater:<layer name>:``.
    """

    model_name = "layered"

    def __init__(self, layers):
        super().__init__()
        if isinstance(layers, (str, bytes, WaveModel)) or not hasattr(layers, "__iter__"):
            raise WarpwaterError(f"layers must be a list of wave models, got {type(layers).__name__}")
        layers = list(layers)
        if not layers:
            raise WarpwaterError("layers must hold at least one wave model, got an empty list")
        for i, layer in enumerate(layers):
            if not isinstance(layer, WaveModel) or isinstance(layer, LayeredWaves):
                allowed = sorted(cls.__name__ for name, cls in MODEL_REGISTRY.items() if name != "layered")
                raise WarpwaterError(
                    f"layers[{i}] must be a WaveModel other than LayeredWaves ({', '.join(allowed)}), "
                    f"got {type(layer).__name__} {repr(layer)[:60]}")
        names = [layer.model_name for layer in layers]
        if len(set(names)) != len(names):
            raise WarpwaterError(f"layers must have distinct model names, got {names}")
        self.layers = layers
        self.Params, self.sample = _layered_types(tuple(type(layer) for layer in layers))
        self.GridParams = self.sample_grid = None
        if any(getattr(type(layer), "sample_grid", None) is not None for layer in layers):
            from .layered_grid import layered_grid_types  # texel-aligned reads of the layers that have them

            self.GridParams, self.sample_grid = layered_grid_types(tuple(type(layer) for layer in layers))

    def update(self, t, device=None):
        for layer in self.layers:
            layer.update(t, device)


    def history_steps(self, dt: float) -> int | None:
        """The longest history of the layers (None if any layer's never forgets)."""
        steps = [layer.history_steps(dt) for layer in self.layers]
        return None if any(h is None for h in steps) else max(steps)

    def reset_history(self) -> None:
        for layer in self.layers:
            layer.reset_history()
    def require(self, outputs):
        """Every layer computes the requested outputs (the layers' samples are summed)."""
        super().require(outputs)
        for layer in self.layers:
            layer.require(outputs)
        return self

    @property
    def time_anchor(self):
        return self.layers[0].time_anchor

    def set_time_anchor(self, t0):
        """Every layer at the same anchor t0 (each checks its own: a layer may also be used alone)."""
        for layer in self.layers:
            layer.set_time_anchor(t0)

    @property
    def has_foam(self):
        return any(layer.has_foam for layer in self.layers)

    def foam_at(self, rest_xz, out=None):
        """Foam coverage of the layers with foam as independent coverages, f = 1 - prod_i (1 - f_i)
        (each f_i its layer's ``foam_at``; :mod:`.layered_foam`); one foam layer's foam as it is."""
        from .layered_foam import combined_foam

        return combined_foam(self, self.layers, lambda k, xz, o: self.layers[k].foam_at(xz, o), rest_xz, out)

    def texel_grid(self, origin, spacing, nx: int, device=None):
        """The layered grid struct for ``sample_grid`` (:mod:`.layered_grid`) when some layer's
        texels coincide with the grid x = origin + (i, j) spacing, else None."""
        from .layered_grid import layered_texel_grid

        return layered_texel_grid(self.layers, origin, spacing, nx, resolve_device(device))

    def foam_on_grid(self, grid, rest_xz, out):
        """:meth:`foam_at` for the vertices of a :meth:`texel_grid` grid: f = 1 - prod_i (1 - f_i),
        each f_i its layer's ``foam_on_grid`` on its part of the grid struct."""
        from .layered_foam import combined_foam, layer_grid_part

        n = len(self.layers)
        return combined_foam(self, self.layers,
                             lambda k, xz, o: self.layers[k].foam_on_grid(layer_grid_part(grid, k, n), xz, o),
                             rest_xz, out)

    def _make_params(self, device):
        def build(layers):
            if len(layers) == 1:
                return layers[0].params(device)
            Params, _ = _layered_types(tuple(type(layer) for layer in layers))
            p = Params()
            p.head = layers[0].params(device)
            p.tail = build(layers[1:])
            return p

        return build(self.layers)

    def to_attributes(self):
        attrs: dict[str, object] = {"layers": [layer.model_name for layer in self.layers]}
        for layer in self.layers:
            for k, v in layer.to_attributes().items():
                attrs[f"{layer.model_name}:{k}"] = v
        return attrs

    @classmethod
    def from_attributes(cls, attrs):
        attrs = dict(attrs)
        if "layers" not in attrs:
            raise WarpwaterError("a 'layered' water model needs the attribute warpwater:layers (model names)")
        names = list(attrs.pop("layers"))
        layers = []
        for name in names:
            prefix = f"{name}:"
            sub = {k[len(prefix):]: v for k, v in attrs.items() if k.startswith(prefix)}
            layers.append(model_class(name).from_attributes(sub))
        unused = [k for k in attrs if k.split(":", 1)[0] not in names]
        if unused:
            raise WarpwaterError(f"layered water model: attributes {unused} belong to no layer in {names}")
        return cls(layers)


register_model("layered")(LayeredWaves)
