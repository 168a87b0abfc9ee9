"""Eye regions: procedural (from morphology parameters) or registered meshes, each with
its lash implantation areas (UV-parameterised lid margins carrying the paper's base frames).
Plain numpy; never imports a renderer."""

from lashgen.eye.morphology import Morphology, APERTURES  # noqa: F401
from lashgen.eye.implantation import ImplantationArea  # noqa: F401
from lashgen.eye.region import EyeRegion, Mesh, build_eye_region, default_eye  # noqa: F401
from lashgen.eye.loading import load_eye  # noqa: F401
