"""Foam of layered models: the layers' foam coverages combined as independent coverages.

A :class:`~warpwater.waves.base.LayeredWaves` whose layers f_1 .. f_m (in layer order) carry foam
covers a point with

    f = 1 - prod_i (1 - f_i)

the coverage of m independent foam layers (a point is bare only where every layer is bare). The
fold runs in layer order, f <- f + f_i (1 - f) (= 1 - (1 - f)(1 - f_i)), in a Warp kernel, each
f_i sampled by its own layer (``foam_at``, or ``foam_on_grid`` on the layer's part of a texel
grid). With one foam layer the result is that layer's foam, bit for bit (no combining launch).

Rounding (u = 2^-24): a step rounds 1 - f, the product and the sum once each, so it errs by at
most 3 u f_new (+ O(u^2)) relative to the exact combination of its float32 inputs; m layers by at
most 3 (m - 1) u f. The result is clamped to [0, 1].
"""

import numpy as np
import warp as wp

from ..core import KERNEL_OPTIONS, WarpwaterError, check_finite, resolve_device

wp.set_module_options(KERNEL_OPTIONS)


@wp.kernel
def combine_coverage(acc: wp.array(dtype=float), f: wp.array(dtype=float)):
    """acc <- acc + f (1 - acc) = 1 - (1 - acc)(1 - f), clamped to [0, 1]."""
    i = wp.tid()
    a = acc[i]
    acc[i] = wp.min(wp.max(a + f[i] * (1.0 - a), 0.0), 1.0)


def foam_layer_indices(layers) -> list[int]:
    """Indices of the layers that have foam, in layer order."""
    return [i for i, layer in enumerate(layers) if layer.has_foam]


def _scratch(owner, count: int, device) -> wp.array:
    """A float scratch array of ``count`` on ``device``, kept on ``owner`` between calls."""
    s = getattr(owner, "_foam_scratch", None)
    if s is None or s.shape[0] != count or s.device != device:
        s = wp.empty(count, dtype=float, device=device)
        owner._foam_scratch = s
    return s


def combined_foam(owner, layers, sample_layer, rest_xz, out=None) -> wp.array:
    """1 - prod_i (1 - f_i) over the foam layers (module docstring) at the rest points ``rest_xz``.

    ``sample_layer(k, rest_xz, out)`` writes layer k's foam into ``out`` (and returns it);
    ``owner`` keeps the scratch array. ``rest_xz`` may be a host (N, 2) array: it is then put on
    the first foam layer's device once, so every layer reads the same float32 points."""
    ks = foam_layer_indices(layers)
    if len(ks) == 1:
        return sample_layer(ks[0], rest_xz, out)
    if not isinstance(rest_xz, wp.array):
        device = resolve_device(getattr(layers[ks[0]], "device", None))
        xz = check_finite("rest_xz", rest_xz)
        if xz.ndim != 2 or xz.shape[1] != 2:
            raise WarpwaterError(f"rest_xz must have shape (N, 2) [m], got {xz.shape}")
        rest_xz = wp.array(xz.astype(np.float32), dtype=wp.vec2, device=device)
    out = sample_layer(ks[0], rest_xz, out)
    scratch = _scratch(owner, out.shape[0], out.device)
    for k in ks[1:]:
        sample_layer(k, rest_xz, scratch)
        wp.launch(combine_coverage, out.shape[0], device=out.device, inputs=[out, scratch])
    return out


def layer_grid_part(grid, k: int, count: int):
    """Layer k's part of a layered grid struct (``layered_grid.layered_texel_grid``: head, tail
    nested in layer order) of ``count`` layers."""
    g = grid
    for _ in range(k):
        g = g.tail
    if k < count - 1:
        g = g.head
    return g
