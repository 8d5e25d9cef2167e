"""tests/conftest.py: a failing test's report names its rng seed and the command that replays it;
``--seed N`` and ``WARPWATER_TEST_SEED=N`` replay the same draws; under
``WARPWATER_ONLY_CUDA_SKIPS=1`` (.ci/run) only a missing CUDA device may skip a test."""

import os
import re
import shutil
import subprocess
import sys

import numpy as np

CONFTEST = os.path.join(os.path.dirname(__file__), "conftest.py")

INNER = '''
def test_draw(rng):
    print("drew", repr(float(rng.random())))
    assert False, "fails on purpose"


def test_skip_no_package():
    import pytest
    pytest.skip("could not import 'somepackage'")


def test_skip_no_cuda():
    import pytest
    pytest.skip("needs a CUDA device")
'''


def run_inner(tmp_path, *args, env=None):
    shutil.copy(CONFTEST, tmp_path / "conftest.py")
    (tmp_path / "test_inner.py").write_text(INNER)
    e = {k: v for k, v in os.environ.items() if k not in ("WARPWATER_TEST_SEED", "WARPWATER_ONLY_CUDA_SKIPS")}
    e.update(env or {})
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", "--rootdir",
                          str(tmp_path), "-c", os.devnull, *args], cwd=tmp_path, env=e, capture_output=True,
                         text=True, timeout=300)
    return out.returncode, out.stdout + out.stderr


def drawn(text):
    return float(re.search(r"drew ([0-9.e-]+)", text).group(1))


def test_failure_names_the_seed_and_the_replay_replays_it(tmp_path):
    rc, text = run_inner(tmp_path, "test_inner.py::test_draw")
    assert rc == 1, text
    m = re.search(r"rng seed (\d+); replay with: (python -m pytest (\S+) --seed \d+)", text)
    assert m, text
    seed, nodeid = int(m.group(1)), m.group(3)
    assert nodeid == "test_inner.py::test_draw"
    first = drawn(text)
    assert first == np.random.default_rng(seed).random()  # the fixture is default_rng(seed)
    # the printed command, and the environment variable, draw the same numbers
    rc2, again = run_inner(tmp_path, nodeid, "--seed", str(seed))
    assert rc2 == 1 and drawn(again) == first and f"rng seed {seed};" in again
    rc3, env = run_inner(tmp_path, nodeid, env={"WARPWATER_TEST_SEED": str(seed)})
    assert rc3 == 1 and drawn(env) == first
    # a fresh run without a seed draws from another seed (2**-32 chance of a clash)
    rc4, other = run_inner(tmp_path, nodeid)
    assert int(re.search(r"rng seed (\d+);", other).group(1)) != seed


def test_bad_seed_is_a_usage_error(tmp_path):
    rc, text = run_inner(tmp_path, "test_inner.py::test_draw", env={"WARPWATER_TEST_SEED": "abc"})
    assert rc == 4 and "WARPWATER_TEST_SEED must be an integer" in text, text


def test_only_cuda_skips_under_ci(tmp_path):
    skips = ("test_inner.py::test_skip_no_package", "test_inner.py::test_skip_no_cuda")
    rc, text = run_inner(tmp_path, *skips)
    assert rc == 0, text  # a developer's run: skips are fine
    rc, text = run_inner(tmp_path, *skips, env={"WARPWATER_ONLY_CUDA_SKIPS": "1"})
    assert rc == 1 and "SKIPPED test_inner.py::test_skip_no_package: could not import" in text, text
    assert "1 skipped for a reason other than CUDA" in text
    rc, text = run_inner(tmp_path, skips[1], env={"WARPWATER_ONLY_CUDA_SKIPS": "1"})
    assert rc == 0, text
