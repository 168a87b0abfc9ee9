"""lashgen: semantic eyelash model, eye-region rendering, fitting and synthetic data.

Importing lashgen is cheap: the model and eye-region code is plain numpy/scipy.
Mitsuba and drjit are imported only by ``lashgen.render`` and the fitting code that
renders.
"""

__version__ = "0.1.0"

from lashgen.errors import LashgenError  # noqa: F401

# point drjit at a usable libLLVM before anything imports it (cheap: no import of drjit);
# see lashgen/render/backend.py
from lashgen.render.backend import configure_llvm as _configure_llvm  # noqa: E402

_configure_llvm()
