"""lashgen: semantic eyelash model, eye-region rendering, fitting and synthetic data.

Importing lashgen is cheap: the model and eye-region code is plain numpy/scipy.
Mitsuba and drjit are imported only by ``lashgen.render`` and the fitting code that
renders.
"""

__version__ = "0.1.0"

from lashgen.errors import LashgenError  # noqa: F401
