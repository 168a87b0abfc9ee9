"""The semantic eyelash model: single-lash arcs, lash-set profiles, sampling, the
population prior, and the parameter and strands files. Plain numpy/scipy."""

from lashgen.model.params import (LASH_MODELS, LIDS, PARAMS, LashSetParams, LidParams, load_params,  # noqa: F401
                                  save_params)
from lashgen.model.prior import Prior, default_params, default_prior, load_prior  # noqa: F401
from lashgen.model.sampling import sample_lashes, place_on_eye  # noqa: F401
from lashgen.model.lashset import LashSet  # noqa: F401
from lashgen.model.strands import Strand, Strands, read_strands, write_strands  # noqa: F401
