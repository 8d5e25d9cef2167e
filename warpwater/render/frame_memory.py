"""Memory a rendered frame needs, estimated before anything is allocated (refuse, don't crash).

Counts per traced pixel (W k x H k for ``supersample`` k), from the arrays the renderer makes
(tests/cli/test_failures.py compares them with the allocations byte for byte / as a bound).
"""

from ..core import check_memory, resolve_device

FRAME_BYTES_PER_PIXEL = 108
"""``Renderer.buffers`` a traced pixel: 7 vec3 arrays (colour, scene colour, position, normal, water
position, normal and refracted position: 84 bytes) and 6 of 4 bytes (depth, material id, water
mask, depth, Fresnel, refracted distance: 24 bytes)."""

WAVEFRONT_BYTES_PER_PIXEL = 504
"""The wavefront schedule's queues a traced pixel: two ray queues (44 bytes an entry) and two
hit queues (76 bytes) of 2 entries a pixel (``WAVEFRONT_QUEUE_FACTOR``), and its int64 RGB
fixed-point accumulator (24 bytes)."""

PASS_BYTES_PER_PIXEL = 160
"""The approximate passes together, a traced pixel: every array hybrid reflections, screen-space
refraction and ray-traced caustics allocate in a first frame sums to 136 bytes a pixel (growth
between two image sizes, so the fixed-size maps cancel)."""

IMAGE_BYTES_PER_PIXEL = 36
"""Host memory to write an output pixel: the float RGB readback (12), an encoder copy (12) and
the encoded bytes (at most 12)."""


def frame_bytes(width: int, height: int, supersample: int = 1, wavefront: bool = False, passes: bool = False) -> int:
    """Bytes the renderer allocates on its device for a ``width`` x ``height`` image traced at
    ``supersample``^2 rays a pixel: the buffers, the wavefront queues, the passes and the
    box-filtered image."""
    traced = int(width) * int(supersample) * int(height) * int(supersample)
    per = FRAME_BYTES_PER_PIXEL + (WAVEFRONT_BYTES_PER_PIXEL if wavefront else 0) + (PASS_BYTES_PER_PIXEL if passes else 0)
    return traced * per + (int(width) * int(height) * 12 if supersample > 1 else 0)


def check_frame_memory(width: int, height: int, supersample: int = 1, device=None, schedule: str = "auto",
                       passes: bool = False, name: str = "width/height") -> int:
    """Raise (naming ``name``) unless a frame of this size fits in the free memory of ``device``
    (and the host, for the image written from it); returns the estimate in bytes."""
    dev = resolve_device(device)
    wavefront = schedule == "wavefront" or (schedule == "auto" and dev.is_cuda)
    buffers = frame_bytes(width, height, supersample, wavefront, passes)
    image = int(width) * int(height) * IMAGE_BYTES_PER_PIXEL
    hint = f"choose a smaller {name}" + (" or --supersample" if supersample > 1 else "")
    if dev.is_cuda:
        check_memory(name, buffers, dev, f"{width} x {height} frame buffers", hint)
        check_memory(name, image, "cpu", "the image read back", hint)
    else:
        check_memory(name, buffers + image, dev, f"{width} x {height} frame buffers and the image", hint)
    return buffers + image


def workers_per_gpu(o: dict, gpu_bytes: int, reserve: float = 0.1) -> tuple[int, int]:
    """How many renderers of the job ``o`` (:func:`~warpwater.render.cli.render_options`) fit on one
    GPU of ``gpu_bytes``, keeping ``reserve`` of it for the scene, BVHs and the CUDA context: K
    frame-parallel workers sharing a GPU each hold a whole frame's buffers. Returns (count, bytes
    one renderer's frame buffers take)."""
    passes = (o["reflections"], o["refraction"], o["caustics"]) != ("raytrace", "raytrace", "none")
    need = frame_bytes(o["width"], o["height"], o["supersample"], True, passes)
    return max(0, int(gpu_bytes * (1.0 - reserve) // max(need, 1))), need
