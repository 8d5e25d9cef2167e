"""Texel-aligned sampling of layered models: a :class:`~warpwater.waves.base.LayeredWaves`
whose layers include one with a ``sample_grid`` (the spectral ocean) samples a regular grid's
vertex v as the sum of its layers in order, each layer by its ``sample_grid`` where it has one
(direct texel reads, :mod:`.ocean_maps`) and by its ``sample`` otherwise; so the layered sum
equals ``LayeredWaves.sample`` wherever each layer's grid read equals its bilinear read.

``sample_grid(params, grid, xz, v, t)`` is the grid sampler's signature; the grid struct of a
layer without one is :class:`NoGrid` (unused).
"""

import functools

import warp as wp

from ..core import KERNEL_OPTIONS
from .base import WaveSample, wave_sample_add

wp.set_module_options(KERNEL_OPTIONS)


@wp.struct
class NoGrid:
    """The grid struct of a layer that samples every point the same way."""

    unused: int


@functools.cache
def plain_grid_types(model_type: type):
    """(NoGrid, sample_grid) of a model that has no texel path: its ``sample``, v ignored."""
    params_type, sample = model_type.Params, model_type.sample

    def plain_sample_grid(p: params_type, g: NoGrid, xz: wp.vec2, v: int, t: float) -> WaveSample:
        return sample(p, xz, t)

    plain_sample_grid.__name__ = plain_sample_grid.__qualname__ = f"plain_sample_grid_{model_type.__name__}"
    return NoGrid, wp.func(plain_sample_grid)


def grid_types(model_type: type):
    """(GridParams, sample_grid) of one layer type."""
    if getattr(model_type, "sample_grid", None) is not None:
        return model_type.GridParams, model_type.sample_grid
    return plain_grid_types(model_type)


@functools.cache
def layered_grid_types(layer_types: tuple[type, ...]):
    """(Grid struct, sample_grid) summing the layers' grid samples in the order of
    ``_layered_types``'s ``layered_sample`` (head + tail)."""
    from .base import _layered_types

    if len(layer_types) == 1:
        return grid_types(layer_types[0])
    head_grid, head_sample = grid_types(layer_types[0])
    tail_grid, tail_sample = layered_grid_types(layer_types[1:])
    params_type, _ = _layered_types(layer_types)

    key = "_".join(t.__name__ for t in layer_types)
    Grid = type(f"LayeredGrid_{key}", (), {"__annotations__": {"head": head_grid, "tail": tail_grid}})
    Grid.__module__ = __name__
    Grid = wp.struct(Grid)

    def layered_sample_grid(p: params_type, g: Grid, xz: wp.vec2, v: int, t: float) -> WaveSample:
        return wave_sample_add(head_sample(p.head, g.head, xz, v, t), tail_sample(p.tail, g.tail, xz, v, t))

    layered_sample_grid.__name__ = layered_sample_grid.__qualname__ = f"layered_sample_grid_{key}"
    return Grid, wp.func(layered_sample_grid)


def layer_grid(layer, origin, spacing, nx: int, device):
    """A layer's grid struct: its ``texel_grid`` (a not-aligned one where that is None), or a NoGrid."""
    if getattr(type(layer), "sample_grid", None) is None:
        return NoGrid()
    g = layer.texel_grid(origin, spacing, nx, device)
    return g if g is not None else layer.texel_grid(origin, spacing, nx, device, always=True)


def layered_texel_grid(layers, origin, spacing, nx: int, device):
    """The layered grid struct of ``layers`` for a regular grid, or None if no layer's texels align."""
    if not any(getattr(type(l), "sample_grid", None) is not None and l.texel_grid(origin, spacing, nx, device)
               is not None for l in layers):
        return None

    def build(ls):
        if len(ls) == 1:
            return layer_grid(ls[0], origin, spacing, nx, device)
        Grid, _ = layered_grid_types(tuple(type(l) for l in ls))
        g = Grid()
        g.head = layer_grid(ls[0], origin, spacing, nx, device)
        g.tail = build(ls[1:])
        return g

    return build(list(layers))
