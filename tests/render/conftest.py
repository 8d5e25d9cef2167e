import logging

import pytest
import warp as wp

wp.config.log_level = logging.WARNING  # (Warp 1.19 has no wp.config.quiet)


def _devices():
    devs = ["cpu"]
    if wp.is_cuda_available():
        devs.append("cuda:0")
    return devs


@pytest.fixture(params=_devices())
def device(request):
    """Every render test runs on the CPU, and on CUDA when present."""
    return request.param
