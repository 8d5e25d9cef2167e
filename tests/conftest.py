import logging
import os
import re
import shlex

import numpy as np
import pytest
import warp as wp

wp.config.log_level = logging.WARNING  # no per-module load lines

SEED_ENV = "WARPWATER_TEST_SEED"
ONLY_CUDA_SKIPS_ENV = "WARPWATER_ONLY_CUDA_SKIPS"  # set by .ci/run
CUDA_REASON = re.compile(r"cuda|gpu|^optional baseline", re.I)
"""Skip reasons CI accepts: a missing CUDA device, and a missing optional peer baseline (torch for
the GPU ocean baseline, Blender's bpy, which needs its own interpreter); each such skip says
"optional baseline: ..." and the tests run where those are installed."""


def pytest_addoption(parser):
    parser.addoption("--seed", type=int, default=None, metavar="N",
                     help=f"seed every `rng` fixture with N (replays a failure; also ${SEED_ENV})")


def _fixed_seed(config):
    seed = config.getoption("--seed")
    if seed is None and os.environ.get(SEED_ENV, "").strip():
        try:
            seed = int(os.environ[SEED_ENV])
        except ValueError:
            raise pytest.UsageError(f"{SEED_ENV} must be an integer, got {os.environ[SEED_ENV]!r}") from None
    if seed is not None and not 0 <= seed < 2**32:
        raise pytest.UsageError(f"--seed / {SEED_ENV} must be in [0, 2**32), got {seed}")
    return seed


def pytest_configure(config):
    config._warpwater_seed = _fixed_seed(config)  # a bad value stops the run before any test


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
    """Random inputs: a fresh seed per test unless ``--seed N`` or ``WARPWATER_TEST_SEED=N`` fixes
    it; a failing test's report names its seed and the command that replays it."""
    seed = getattr(request.config, "_warpwater_seed", None)
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**32))
    request.node.user_properties.append(("seed", seed))
    request.node._warpwater_seed = seed
    return np.random.default_rng(seed)


def replay_command(nodeid: str, seed: int) -> str:
    return f"python -m pytest {shlex.quote(nodeid)} --seed {seed}"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    seed = getattr(item, "_warpwater_seed", None)
    if report.failed and seed is not None:
        report.sections.append(("rng seed", f"rng seed {seed}; replay with: {replay_command(item.nodeid, seed)}"))


def _skip_reason(report) -> str:
    lr = report.longrepr
    reason = str(lr[2]) if isinstance(lr, tuple) and len(lr) == 3 else str(lr)
    return reason.removeprefix("Skipped: ")


def pytest_sessionfinish(session, exitstatus):
    """Under ``WARPWATER_ONLY_CUDA_SKIPS=1`` (CI) a test skipped for any reason but a missing CUDA
    device (a missing package, a pending feature) fails the run: CI installs all the CPU tests need."""
    if not os.environ.get(ONLY_CUDA_SKIPS_ENV):
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None:
        return
    bad = [(r.nodeid, _skip_reason(r)) for r in reporter.stats.get("skipped", [])
           if not CUDA_REASON.search(_skip_reason(r))]
    if bad:
        reporter.ensure_newline()
        reporter.write_sep("=", f"{len(bad)} skipped for a reason other than CUDA ({ONLY_CUDA_SKIPS_ENV})", red=True)
        for nodeid, reason in bad:
            reporter.write_line(f"SKIPPED {nodeid}: {reason}")
        if session.exitstatus in (0, pytest.ExitCode.NO_TESTS_COLLECTED):
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def band_spy(request, monkeypatch):
    """{kernel key: most bands one launch of it was split into} for launches through
    ``warpwater.cpu_threads.launch`` (banded launches made with a name imported before the spy,
    such as the ocean's, are not counted); launches of more than the test module's
    ``BAND_SPY_MIN_ELEMENTS`` (default 16) elements split; the thread setting restored afterwards."""
    from warpwater import cpu_threads

    seen, current = {}, []
    real_launch, real_bands = cpu_threads.launch, cpu_threads.bands

    def launch(kernel, *args, **kwargs):
        current.append(kernel.key)
        try:
            real_launch(kernel, *args, **kwargs)
        finally:
            current.pop()

    def bands(*args, **kwargs):
        parts = real_bands(*args, **kwargs)
        if current:
            seen[current[-1]] = max(seen.get(current[-1], 0), len(parts))
        return parts

    monkeypatch.setattr(cpu_threads, "launch", launch)
    monkeypatch.setattr(cpu_threads, "bands", bands)
    monkeypatch.setattr(cpu_threads, "MIN_BAND_ELEMENTS", getattr(request.module, "BAND_SPY_MIN_ELEMENTS", 16))
    yield seen
    cpu_threads.set_cpu_threads(None)
