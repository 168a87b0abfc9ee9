"""Multi-view captures: the versioned capture format (:mod:`lashgen.capture.format`,
plain numpy) and ``lashgen capture``, which renders one individual from every camera of a
rig (:mod:`lashgen.capture.run`, imports the renderer when called)."""

from lashgen.capture.format import CAPTURE_VERSION, Capture, View, camera_from_row, strands_in_views  # noqa: F401
