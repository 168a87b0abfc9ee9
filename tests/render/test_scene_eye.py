"""The rendered eye region (lashgen/render/scene.py materials on lashgen/eye/region.py
meshes): what a person looking at the image would notice."""

import copy

import numpy as np
import pytest

from lashgen.camera import Camera, look_at
from lashgen.image import luminance

# Front view of the default eye's fissure: 30 mm across 240 px (0.125 mm per pixel), pinhole
WIDTH, HEIGHT, DISTANCE = 240, 120, 110.0
ENV = [{"name": "room", "type": "environment", "top": 1.0, "bottom": 0.5, "colour_temperature": 6500}]


@pytest.fixture(scope="module")
def front_renders(mi, eye):
    """Two renders (seeds 1, 2) of the bare eye region under a smooth environment, with a
    uniform sclera albedo (so any brightness step in the white of the eye comes from the
    geometry, the shading or another surface's texture, not from a vessel)."""
    from lashgen.render import scene as S

    cam = Camera(WIDTH, HEIGHT, float(np.degrees(2 * np.arctan(15.0 / DISTANCE))),
                 look_at([0.0, 0.0, 11.0 + DISTANCE], [0.0, 0.0, 11.0], [0.0, 1.0, 0.0]), 0.0, DISTANCE, "front")
    bank = S._sclera_bank
    S._sclera_bank = lambda v: np.full_like(bank(v), 0.65)
    try:
        scene, _ = S.build_scene(mi, eye, None, [cam], ENV, S.Look(), spp=32, target=[0, 0, 11], include_lashes=False)
        shots = [np.asarray(mi.render(scene, spp=32, seed=s), dtype=np.float64) for s in (1, 2)]
    finally:
        S._sclera_bank = bank
    return cam, shots


def step_profile(profile, k=4):
    """Local steps of a profile (n,): mean of the next k values minus the mean of the k before,
    less the step a straight line through the 3k values around would have (so smooth shading
    gives ~0); (n - 4k,) values, one per position between 2k and n - 2k."""
    c = np.concatenate([[0.0], np.cumsum(profile)])
    mean = lambda a: (c[a + k] - c[a]) / k  # mean of profile[a:a + k]
    i = np.arange(2 * k, len(profile) - 2 * k + 1)
    step = mean(i) - mean(i - k)
    trend = 0.5 * ((mean(i + k) - mean(i)) + (mean(i - k) - mean(i - 2 * k)))
    return step - trend


def test_the_white_of_the_eye_has_no_step_beside_the_iris(front_renders, eye):
    """From the limbus out towards both canthi, in the middle of the fissure, the sclera's
    brightness and tint change smoothly: no step between neighbouring columns larger than 5
    times the render noise (estimated from the second seed). The seam this guards against:
    the conjunctiva mesh cut through the eyeball along a straight line 7.5 mm from the axis,
    with its own texture and normals, leaving a band with a hard vertical edge beside the iris
    (a 13 % luminance step there, 9 times the noise in this set-up)."""
    from lashgen.eye.region import CARUNCLE_HALF_WIDTHS, CARUNCLE_INSET, LIMBUS_MARGIN

    cam, (a, b) = front_renders
    m = eye.morphology
    rho = m.iris_radius + LIMBUS_MARGIN
    (u_med, _), (u_lat, _) = cam.project(np.array([eye.landmarks["inner_corner"], eye.landmarks["outer_corner"]]))[0]
    limbus, _ = cam.project(np.array([[-rho, 0, 0], [rho, 0, 0]]) + [0, 0, np.sqrt(m.eyeball_radius ** 2 - rho ** 2)])
    rows_px = cam.project(np.array([[0, -1.5, 12.0], [0, 1.5, 12.0]]))[0][:, 1]
    rows = slice(int(rows_px.min()), int(np.ceil(rows_px.max())))  # |y| < 1.5 mm
    px_per_mm = (limbus[1, 0] - limbus[0, 0]) / (2 * rho)
    # columns from 0.5 mm outside the limbus to 3 mm short of the outer canthus and to where
    # the pink caruncle begins to fade in at the inner one
    caruncle = CARUNCLE_INSET + 1.5 * CARUNCLE_HALF_WIDTHS[0]
    sides = [np.arange(int(u_med + caruncle * px_per_mm), int(limbus[0, 0] - 0.5 * px_per_mm)),
             np.arange(int(limbus[1, 0] + 0.5 * px_per_mm) + 1, int(u_lat - 3 * px_per_mm))]
    for cols in sides:
        assert len(cols) > 20
        for channel in (luminance, lambda x: x[..., 0] - x[..., 1]):  # brightness, redness
            pa, pb = channel(a)[rows].mean(axis=0)[cols], channel(b)[rows].mean(axis=0)[cols]
            sa, sb = step_profile(pa), step_profile(pb)
            noise = np.std(sa - sb) / np.sqrt(2)  # of one step value
            assert np.abs(sa).max() < 5 * noise, (np.abs(sa).max(), noise)
        assert luminance(a)[rows][:, cols].mean() > 0.2 * luminance(a).max()  # the lit white, not a gap


def test_the_upper_lid_shadows_the_eyeball_below_it(mi, eye, studio):
    """Under the studio rig's lights (key and top light from above), the white of the eye
    just below the upper lid's margin gets less light than it would without the lids, and
    the shadow fades within a few mm (7-15 % at 0.2 mm, 2-4 % at 2 mm in a 480x240 render)."""
    from lashgen.render import scene as S

    cam = Camera(WIDTH, HEIGHT, float(np.degrees(2 * np.arctan(15.0 / DISTANCE))),
                 look_at([0.0, 0.0, 11.0 + DISTANCE], [0.0, 0.0, 11.0], [0.0, 1.0, 0.0]), 0.0, DISTANCE, "front")
    bank = S._sclera_bank
    S._sclera_bank = lambda v: np.full_like(bank(v), 0.6)
    try:
        shots = []
        for drop in ((), ("skin", "tear_upper", "tear_lower")):
            region = copy.copy(eye)
            region.meshes = {k: v for k, v in eye.meshes.items() if k not in drop}
            scene, _ = S.build_scene(mi, region, None, [cam], studio.lights, S.Look(), spp=32, target=studio.target)
            shots.append(luminance(np.asarray(mi.render(scene, spp=32, seed=3), dtype=np.float64)))
    finally:
        S._sclera_bank = bank
    ratio = shots[0] / np.maximum(shots[1], 1e-6)
    upper = eye.landmarks["upper_margin_posterior"]
    r = eye.eyeball_radius

    def lit(below):
        out = []
        for x in (-8.0, -7.0, 7.0, 8.0):
            y = np.interp(x, upper[:, 0], upper[:, 1]) - below
            (u, v), = cam.project(np.array([[x, y, np.sqrt(r * r - x * x - y * y)]]))[0]
            out.append(ratio[int(v) - 1:int(v) + 2, int(u) - 1:int(u) + 2].mean())
        return np.array(out)

    near, far = lit(0.2), lit(2.5)
    assert (near < 0.95).all(), near
    assert (near < far - 0.03).all(), (near, far)
