"""The quick stability report, measured once on the CPU for every bench test that needs its
sections (test_stability.py checks what they measure; test_plan.py that a table records them)."""

import pytest

from warpwater.bench import stability


@pytest.fixture(scope="session")
def quick_stability(tmp_path_factory):
    """``python -m warpwater.bench.stability --quick --device cpu`` run once: the doc it wrote and
    the sections it measured (recorded on their way to the doc, not measured a second time)."""
    out = tmp_path_factory.mktemp("stab") / "stability.md"
    real = stability.run_stability
    got = []

    def recording(*args, **kwargs):
        got.append(real(*args, **kwargs))
        return got[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(stability, "run_stability", recording)
        stability.main(["--out", str(out), "--quick", "--device", "cpu"])
    assert len(got) == 1
    return {"out": out, "sections": got[0]}
