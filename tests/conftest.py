import os

import pytest

# quiet, deterministic runs; render tests pick the LLVM backend
os.environ.setdefault("LASHGEN_QUIET", "1")


@pytest.fixture(scope="session")
def mi():
    from lashgen.render.backend import mitsuba

    return mitsuba("llvm_ad_rgb")
