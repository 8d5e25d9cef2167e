import logging

import numpy as np
import pytest
import warp as wp

wp.config.log_level = logging.WARNING  # no per-module load lines


def _devices():
    devs = ["cpu"]
    if wp.is_cuda_available():
        devs.append("cuda:0")
    return devs


@pytest.fixture(params=_devices())
def device(request):
    """Every test taking ``device`` runs on the CPU, and on cuda:0 when one is present."""
    return request.param


@pytest.fixture
def rng(request):
    """Fresh random inputs per run; the seed is printed on failure so a case can be replayed."""
    seed = int(np.random.SeedSequence().entropy % (2**32))
    request.node.user_properties.append(("seed", seed))
    print(f"rng seed {seed}")
    return np.random.default_rng(seed)
