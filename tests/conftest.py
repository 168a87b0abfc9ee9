import os

import pytest

# quiet, deterministic runs; render tests pick the LLVM backend
os.environ.setdefault("LASHGEN_QUIET", "1")


@pytest.fixture(scope="session")
def mi():
    from lashgen.render.backend import mitsuba

    return mitsuba("llvm_ad_rgb")


@pytest.fixture
def fake_synth(tmp_path):
    """Factory: fake_synth(n=4, width=64, height=48, seed=0) -> a tiny synth-layout folder."""
    from tests.fake_synth import make_fake_synth

    def make(**kw):
        return make_fake_synth(tmp_path / f"synth{len(list(tmp_path.iterdir()))}", **kw)

    return make
