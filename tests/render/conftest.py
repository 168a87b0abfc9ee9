import numpy as np
import pytest


@pytest.fixture(scope="session")
def eye():
    from lashgen.eye import default_eye

    return default_eye()


@pytest.fixture(scope="session")
def lashes(eye):
    from lashgen.model import default_params, sample_lashes

    return sample_lashes(default_params(), eye, 0)


@pytest.fixture(scope="session")
def studio():
    from lashgen.render.rigs import load_rig

    return load_rig("studio")


@pytest.fixture(scope="session")
def small_scene(mi, eye, lashes, studio, tmp_path_factory):
    """The default person on the default eye, studio rig, 200x150, sharp focus."""
    from lashgen.render.scene import Look, build_scene

    cam = studio.cameras_at(200, 150)[0]
    cam.aperture_radius = 0.3
    scene, info = build_scene(mi, eye, lashes, [cam], studio.lights, Look(), spp=8, target=studio.target,
                              workdir=str(tmp_path_factory.mktemp("scene")))
    return scene, info, cam
