import os
import subprocess
import sys
from pathlib import Path

import pytest

from lashgen.render import backend


def test_a_new_libllvm_is_found_and_used(mi):
    path = os.environ.get("DRJIT_LIBLLVM_PATH")
    assert path and os.path.isfile(path)
    assert "LLVM-15" not in path and "LLVM-14" not in path
    assert backend.variant() in ("llvm_ad_rgb", "cuda_ad_rgb")


RENDERER_FREE = ["lashgen", "lashgen.model", "lashgen.eye", "lashgen.estimate", "lashgen.camera",
                 "lashgen.capture.format", "lashgen.reconstruct"]


def estimate_modules():
    """Every module of lashgen.estimate (the package has no __init__ that imports them)."""
    root = Path(__file__).resolve().parents[2] / "lashgen" / "estimate"
    return sorted(f"lashgen.estimate.{p.stem}" for p in root.glob("*.py") if p.stem != "__init__")


@pytest.mark.parametrize("module", RENDERER_FREE + ["estimate-modules", "lashgen.cli"])
def test_importing_lashgen_does_not_import_mitsuba(module):
    """Each renderer-free package, imported alone in a fresh interpreter (and used, for the
    model), leaves neither mitsuba nor drjit in sys.modules; so does the CLI's parser."""
    modules = estimate_modules() if module == "estimate-modules" else [module]
    code = "import importlib, sys\n" + "".join(f"importlib.import_module({m!r})\n" for m in modules)
    if module == "lashgen.model":
        code += "from lashgen.model import default_params, sample_lashes\nsample_lashes(default_params())\n"
    if module == "lashgen.cli":
        code += "import lashgen.cli\nlashgen.cli.build_parser()\n"
    code += "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mitsuba', 'drjit')))\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", (module, r.stdout)


def test_a_conflicting_variant_is_refused_not_switched(mi):
    from lashgen.errors import LashgenError

    chosen = backend.variant()
    other = "scalar_rgb" if chosen != "scalar_rgb" else "llvm_ad_rgb"
    assert backend.mitsuba() is mi and backend.mitsuba(chosen) is mi and backend.mitsuba("auto") is mi
    with pytest.raises(LashgenError, match=f"variant: {other} asked for, but this process already renders with {chosen}"):
        backend.mitsuba(other)
    assert backend.variant() == chosen and mi.variant() == chosen  # nothing switched
