"""Test inputs: the capture rig's cameras and the synthetic maps / captures of
:mod:`lashgen.reconstruct.synthetic`."""

from lashgen.reconstruct.synthetic import draw_map, synthetic_maps  # noqa: F401
from lashgen.reconstruct import synthetic


def rig_cameras(width=512, height=384, names=None):
    from lashgen.render.rigs import load_rig

    return load_rig("capture12").cameras_at(width, height, names=names)


def write_capture(root, *, width=384, height=288, names=("cam01", "cam02", "cam05"), n_lashes=12, seed=5):
    return synthetic.write_capture(root, rig_cameras(width, height, names=list(names)), n_lashes=n_lashes, seed=seed)
