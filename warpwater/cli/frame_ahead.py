"""``warpwater demo``'s picture, ray-traced on a worker thread while the main thread simulates.

On a cold kernel cache most of a first demo is compiling, one Warp module at a time, and the
ray tracer's modules are a third of it (the colour kernel alone ~9 of ~22 CPU seconds on a
2-core machine). Warp compiles modules from several threads at once (its code generation is
serialised, the C++ compile releases the GIL), and so do its CPU launches, so rendering frame 0
beside the simulation compiles the two halves on two cores.

The worker renders its own copy of the scene, built by ``make_scene`` (the demo's
``default_scene`` again, deterministic), because a scene's water keeps per-time state (its
ocean maps, its cached surface) that the simulation moves on; frame 0 is the same picture either
way. ``warpwater demo`` starts it before the simulation on the CPU only: on a GPU both threads
would share the device's stream, which a CUDA graph capture must have to itself; there it runs
after the simulation. The worker keeps the linear image in memory only;
:meth:`FrameAhead.save` writes the PNG (atomically) on the calling thread, so an interrupted
demo leaves no partial file behind.
"""

from __future__ import annotations

import threading


class FrameAhead:
    """Ray-trace frame ``t`` of ``make_scene()`` on a worker thread from :meth:`start` on;
    :meth:`save` waits and writes it."""

    def __init__(self, make_scene, t: float, width: int, height: int, device=None, supersample: int | None = None):
        self._image = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._render, args=(make_scene, t, width, height, device, supersample),
                                        name="warpwater-frame-ahead", daemon=True)
        self._started = False

    def start(self) -> "FrameAhead":
        """Start the worker (once); :meth:`wait` starts it too."""
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def _render(self, make_scene, t, width, height, device, supersample):
        try:
            from warpwater.render.scene_adapter import DEFAULT_SUPERSAMPLE, render_scene

            ss = DEFAULT_SUPERSAMPLE if supersample is None else supersample
            self._image, _ = render_scene(make_scene(), t, width, height, device, buffers=False, supersample=ss)
        except BaseException as exc:  # noqa: BLE001 (re-raised on the caller's thread by save)
            self._error = exc

    def wait(self):
        """The linear RGB image (an (H, W) vec3 wp.array); re-raises the worker's error."""
        self.start()._thread.join()
        if self._error is not None:
            raise self._error
        return self._image

    def save(self, path) -> str:
        """Wait for the image and write it as a tone-mapped sRGB PNG (as ``render_png``)."""
        from warpwater.core import check_output_path
        from warpwater.render.image import save_image

        check_output_path("png path", path)
        return save_image(path, self.wait())
