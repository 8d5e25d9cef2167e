"""The renderer's per-pixel launches across every CPU core (:mod:`warpwater.cpu_threads`).

A banded kernel takes ``band_start: int`` as its last parameter and adds it to its first launch
index (a row of a 2-D launch, a thread of a 1-D one); every element writes only its own
pixels, so a frame drawn in bands equals the one-thread frame bit for bit. On CUDA it is one
launch with ``band_start = 0`` and the given ``block_dim``.
"""

import warp as wp

from .. import cpu_threads


def launch(kernel, dim, inputs, outputs=(), device=None, block_dim: int = 256) -> None:
    """``wp.launch(kernel, dim, inputs + outputs + [band_start])``: split into bands of the first
    axis on the CPU (:func:`warpwater.cpu_threads.launch`), one launch of ``block_dim`` threads a
    block on CUDA."""
    device = wp.get_device(device)
    if device.is_cpu:
        cpu_threads.launch(kernel, dim, inputs, outputs, device=device, axis=0)
    else:
        wp.launch(kernel, dim, inputs=list(inputs) + list(outputs) + [0], device=device, block_dim=block_dim)
