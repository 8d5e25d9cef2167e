"""Batched worlds: W independent copies of a set of bodies, each on its own sea, in one model.

:func:`build_worlds` replicates a template (a list of :class:`BodySpec` or a
:class:`BodyBuilder`) W times into one :class:`BodyModel`: world w holds bodies
[w n, (w + 1) n) (n template bodies) and ``body_world`` = w for them. The model is stepped with
``BodySolver.step(model, seas, ...)`` where ``seas`` is a
:class:`~warpwater.waves.world_seas.WorldSeas` of W worlds: every body kernel samples the water
of its own world, so worlds never interact, and all W are advanced by the same launches (one
launch per kernel per substep, whatever W). Bodies of different worlds occupy the same space
(each world has its own coordinates).

Exactness: a body's wrench and integration read only its own body, its own world's sea and the
model's per-body constants, and on the CPU each body sums its samples in index order, so world w
stepped in the batch equals its bodies stepped alone on ``seas.world(w)`` with the same substep
count, bit for bit (tests/bodies/test_worlds.py). On CUDA the sample wrenches are added with
atomics, whose order varies: equal to float32 round-off of a sum, as between two runs alone.

:func:`reset_worlds` copies poses and velocities of the bodies of the worlds a mask selects
(one kernel, no per-world host work): the reset of finished episodes in a learning pipeline.
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_int
from .builder import BodyBuilder
from .model import BodyModel
from .state import BodyState

wp.set_module_options(KERNEL_OPTIONS)

MAX_WORLDS = 1 << 20


def build_worlds(template, world_count: int, device=None, settings=None) -> BodyModel:
    """A :class:`BodyModel` of ``world_count`` copies of ``template`` (list of ``BodySpec`` or a
    ``BodyBuilder``); ``settings`` (``BodySolverSettings``): drag defaults for specs."""
    if isinstance(world_count, bool) or not isinstance(world_count, (int, np.integer)):
        raise WarpwaterError(f"world_count must be an integer in [1, {MAX_WORLDS}], got {world_count!r}")
    world_count = check_int("world_count", world_count, 1, MAX_WORLDS)
    if isinstance(template, BodyBuilder):
        builder = template
    else:
        if isinstance(template, (str, bytes)) or not hasattr(template, "__iter__"):
            raise WarpwaterError(f"template must be a BodyBuilder or a list of BodySpec, got {type(template).__name__}")
        builder = BodyBuilder()
        for spec in template:
            if not hasattr(spec, "add_to"):
                raise WarpwaterError(f"template must hold BodySpec entries, got {type(spec).__name__}")
            spec.add_to(builder, settings)
    n = builder.body_count
    if n == 0:
        raise WarpwaterError("template must hold at least one body")
    batch = BodyBuilder()
    batch._bodies = list(builder._bodies) * world_count  # the template's (read-only) body records, W times
    model = batch.finalize(device)
    model.body_world = wp.array(np.repeat(np.arange(world_count, dtype=np.int32), n), dtype=wp.int32,
                                device=model.device)
    model.world_count = world_count
    model.world_body_count = n
    return model


@wp.kernel
def reset_selected_worlds(
    body_world: wp.array(dtype=wp.int32),
    world_mask: wp.array(dtype=wp.int32),
    source_q: wp.array(dtype=wp.transform),
    source_qd: wp.array(dtype=wp.spatial_vector),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    body_f_ext: wp.array(dtype=wp.spatial_vector),
):
    """Bodies of worlds with ``world_mask[w]`` != 0 take ``source_q``, ``source_qd`` and a zero
    external wrench; the others are not written."""
    b = wp.tid()
    if world_mask[body_world[b]] != 0:
        body_q[b] = source_q[b]
        body_qd[b] = source_qd[b]
        body_f_ext[b] = wp.spatial_vector()


def world_mask(model: BodyModel, worlds) -> wp.array:
    """An int32 device mask (world_count,) from world indices, a bool/int array of world_count
    entries (host), or an int32 ``wp.array`` of world_count entries (returned as is)."""
    w = model.world_count
    if isinstance(worlds, wp.array):
        if worlds.shape != (w,) or worlds.dtype != wp.int32:
            raise WarpwaterError(f"worlds must be an int32 wp.array of shape ({w},), got {worlds.dtype} {worlds.shape}")
        if worlds.device != model.device:
            raise WarpwaterError(f"worlds lives on {worlds.device} but the model on {model.device}")
        return worlds
    arr = np.asarray(worlds)
    if arr.dtype == bool:
        if arr.shape != (w,):
            raise WarpwaterError(f"a boolean worlds mask must have shape ({w},), got {arr.shape}")
        mask = arr.astype(np.int32)
    else:
        arr = np.atleast_1d(arr)
        if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)) or ((arr < 0) | (arr >= w)).any():
            raise WarpwaterError(f"worlds must be world indices in [0, {w - 1}] or a boolean mask of {w}, got {worlds!r}")
        mask = np.zeros(w, dtype=np.int32)
        mask[arr] = 1
    return wp.array(mask, dtype=wp.int32, device=model.device)


def reset_worlds(model: BodyModel, state: BodyState, worlds, body_q=None, body_qd=None, seas=None,
                 seeds=None) -> None:
    """Reset the bodies of the selected ``worlds`` (see :func:`world_mask`) in ``state`` to
    ``body_q`` / ``body_qd`` (device arrays of body_count entries; default the model's initial
    pose and velocity) and zero their external wrench; other worlds are untouched. With ``seas``
    (a ``WorldSeas`` from ``from_wind``) and ``seeds`` (one per selected world, ``worlds`` given
    on the host), the selected worlds also get new seas (``WorldSeas.reseed``)."""
    if model.world_count == 0:
        raise WarpwaterError("reset_worlds needs a batched model (build_worlds); this model has no worlds")
    if not isinstance(state, BodyState) or state.body_count != model.body_count:
        raise WarpwaterError("state must be a BodyState of this model (model.state())")
    mask = world_mask(model, worlds)
    if (seas is None) != (seeds is None):
        raise WarpwaterError("give both seas and seeds to reseed the reset worlds, or neither")
    src_q = model.body_q if body_q is None else body_q
    src_qd = model.body_qd if body_qd is None else body_qd
    for name, arr, dtype in (("body_q", src_q, wp.transform), ("body_qd", src_qd, wp.spatial_vector)):
        if not isinstance(arr, wp.array) or arr.shape != (model.body_count,) or arr.dtype != dtype \
                or arr.device != model.device:
            raise WarpwaterError(f"{name} must be a wp.array of {model.body_count} {dtype.__name__} on {model.device}")
    if seas is not None:
        if isinstance(worlds, wp.array):
            raise WarpwaterError("reseeding needs worlds on the host (indices or a boolean mask), got a device mask")
        if getattr(seas, "world_count", None) != model.world_count:
            raise WarpwaterError(f"seas must be a WorldSeas of {model.world_count} worlds, got {seas!r}")
        # (poses checked first: a refused reset changes nothing)
        seas.reseed(np.flatnonzero(mask.numpy()), seeds)
    wp.launch(reset_selected_worlds, dim=model.body_count, device=model.device,
              inputs=[model.body_world, mask, src_q, src_qd],
              outputs=[state.body_q, state.body_qd, state.body_f_ext])


__all__ = ["build_worlds", "reset_worlds", "world_mask"]
