"""How GPU jobs on Ray share the session's GPUs (warpwater.ray_session.gpus_per_task): the
arithmetic, against a session object that reports the given resources."""

import pytest

from warpwater.core import WarpwaterError
from warpwater.ray_session import gpus_per_task, worker_threads


class _Session:
    def __init__(self, gpus):
        self.gpus = gpus

    def cluster_resources(self):
        return {"CPU": 16.0, "GPU": self.gpus} if self.gpus is not None else {"CPU": 16.0}


@pytest.mark.parametrize("gpus,workers,share", [(1, 1, 1.0), (1, 2, 0.5), (1, 3, 0.3333), (1, 4, 0.25),
                                                (8, 8, 1.0), (8, 4, 1.0), (8, 12, 0.5), (8, 64, 0.125),
                                                (2, 7, 0.25)])
def test_k_workers_share_g_gpus(gpus, workers, share):
    s = gpus_per_task(_Session(float(gpus)), workers)
    assert s == share
    per_gpu = int(1.0 / s + 1e-9)  # tasks Ray can pack on one GPU
    assert per_gpu * gpus >= workers and s * per_gpu <= 1.0  # all K run at once, no GPU oversubscribed


@pytest.mark.parametrize("gpus", [None, 0.0, 0.5])
def test_a_session_without_a_gpu_is_refused(gpus):
    with pytest.raises(WarpwaterError, match=r"--device cuda: the Ray session has no GPU"):
        gpus_per_task(_Session(gpus), 2)


def test_worker_threads_split_the_cores_locally():
    import os

    cores = len(os.sched_getaffinity(0))
    assert worker_threads(2, None, False) == max(1, cores // 2)
    assert worker_threads(2, None, True) == max(1, cores // 2)  # a GPU worker's host work (PNG deflate)
    assert worker_threads(2, "head:6379", False) == 1
    assert worker_threads(2, "head:6379", True) is None


def test_workers_a_gpu_holds_by_frame_memory():
    """K workers sharing a GPU each hold a whole frame: 4 at 3840 x 2160, supersample 2 ran an H100
    (80 GB) out of memory; the estimate allows 3 there and refuses 4."""
    from warpwater.render.frame_memory import WAVEFRONT_BYTES_PER_PIXEL, workers_per_gpu

    o = dict(width=3840, height=2160, supersample=2, reflections="raytrace", refraction="raytrace", caustics="none")
    fit, need = workers_per_gpu(o, 80 * 10**9)
    traced = 3840 * 2160 * 4
    assert need == traced * (108 + WAVEFRONT_BYTES_PER_PIXEL) + 3840 * 2160 * 12
    assert fit == 3 and 4 * need > 80e9
    o.update(width=1920, height=1080)
    assert workers_per_gpu(o, 80 * 10**9)[0] == 14
