import os

from lashgen.render import backend


def test_a_new_libllvm_is_found_and_used(mi):
    path = os.environ.get("DRJIT_LIBLLVM_PATH")
    assert path and os.path.isfile(path)
    assert "LLVM-15" not in path and "LLVM-14" not in path
    assert backend.variant() in ("llvm_ad_rgb", "cuda_ad_rgb")


def test_importing_lashgen_does_not_import_mitsuba():
    import subprocess
    import sys

    code = ("import sys, lashgen, lashgen.model, lashgen.eye, lashgen.cli; "
            "from lashgen.model import sample_lashes, default_params; sample_lashes(default_params()); "
            "print('mitsuba' in sys.modules or 'drjit' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def test_a_conflicting_variant_is_refused_not_switched(mi):
    import pytest

    from lashgen.errors import LashgenError

    chosen = backend.variant()
    other = "scalar_rgb" if chosen != "scalar_rgb" else "llvm_ad_rgb"
    assert backend.mitsuba() is mi and backend.mitsuba(chosen) is mi and backend.mitsuba("auto") is mi
    with pytest.raises(LashgenError, match=f"variant: {other} asked for, but this process already renders with {chosen}"):
        backend.mitsuba(other)
    assert backend.variant() == chosen and mi.variant() == chosen  # nothing switched
