"""Render frame k of a job in any order and get the serial loop's bits, also where the water
carries state from frame to frame.

Frame k is at t_k = ``--time`` + k / fps. A wave model whose update at t depends only on t
(every analytic model, a played-back stage) gives frame k from t_k alone. The spectral ocean's
foam decays from its previous update and forgets it after h updates
(:meth:`~warpwater.waves.base.WaveModel.history_steps`): the serial loop, which updates at
t_0, t_1, ..., has at t_k what any process has after updating at t_{k-h} .. t_{k-1}, t_k, whatever
it did before. So before rendering k a process replays the updates it lacks (the wave models
alone: no meshing, no tracing): none after its frame k - 1, the ones after its last frame when that is within
[k - h, k), else t_{max(0, k-h)} .. t_{k-1}, starting with the model's
:meth:`~warpwater.waves.base.WaveModel.reset_history` when the replay starts at frame 0 (where the
serial loop's foam starts). A model whose state never forgets (the dynamic-wave layer; h None) can
only be rendered in order by one process: :func:`history_frames` says so and the callers refuse
``--workers`` / ``--resume`` for it.
"""

from __future__ import annotations


def _models(renderer):
    """The wave models the renderer updates per frame (not those of played-back water)."""
    water = getattr(renderer, "water", None)
    surfaces = list(getattr(water, "surfaces", ())) if water is not None else []
    playback = list(getattr(water, "playback", None) or [None] * len(surfaces))
    for surf, play in zip(surfaces, playback):
        model = getattr(surf, "model", None)
        if model is not None and play is None:
            yield model


def history_frames(renderer, fps: float) -> int | None:
    """The longest history (updates 1/fps apart) of the renderer's wave models: 0 when every frame
    is a function of its time, None when some state is never forgotten."""
    steps = [m.history_steps(1.0 / fps) for m in _models(renderer)]
    if any(h is None for h in steps):
        return None
    return max(steps, default=0)


class FrameClock:
    """Which frame a renderer's water is at, and the replay that brings it to frame k (module
    docstring). One per renderer."""

    def __init__(self, renderer, start_time: float, fps: float):
        self.renderer = renderer
        self.start_time = float(start_time)
        self.fps = float(fps)
        self.history = history_frames(renderer, fps)
        self.last: int | None = None
        self.replayed = 0
        """Updates replayed so far (not rendered): the price of rendering out of order."""

    def time(self, k: int) -> float:
        return self.start_time + k / self.fps  # the serial loop's expression (render.cli.render_frame)

    def prepare(self, k: int) -> None:
        """Replay the water updates frame ``k`` needs; call just before rendering k, then
        :meth:`done`."""
        h = self.history
        if k == 0 and h != 0:
            self._reset()  # the job's history starts at its frame 0, whatever the renderer did before
        in_order = self.last == k - 1 or (self.last is None and k == 0)
        if h == 0 or in_order:
            return
        if h is None:
            raise RuntimeError(f"frame {k} after frame {self.last}: a wave model that never forgets its state can "
                               "only be rendered in order")
        last = self.last
        start = last + 1 if last is not None and k - h <= last < k else max(0, k - h)
        if start == 0:
            self._reset()
        models = list(_models(self.renderer))
        for j in range(start, k):
            for m in models:  # the models alone: the meshes and BVHs of frame k are made from t_k
                m.update(self.time(j))
            self.replayed += 1

    def _reset(self) -> None:
        for m in _models(self.renderer):
            m.reset_history()

    def done(self, k: int) -> None:
        self.last = k
