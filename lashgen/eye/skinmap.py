"""Where the features of the skin lie in its texture space (plain numpy).

The procedural skin mesh's uv is planar: ``uv = (x, y) / SKIN_UV_SPAN + 0.5`` of the *left*
eye's vertices (region.build_eye_region computes it before a right eye is mirrored), so a
texture drawn in the left eye's (x, y) frame, in mm, lands on the right skin of either eye.
``skin_features`` gives the lid margins, the upper-lid crease, the canthi and the brow line
in that frame, for the skin textures and the hair on the skin.
"""

from dataclasses import dataclass

import numpy as np

from lashgen.eye.region import (BROW_WIDTH, BROW_Y, CREASE_OFFSET, CREASE_RISE, SKIN_UV_SPAN,
                                fissure_outline)

# The brow's hairs grow from the brow ridge's lower half up to BROW_ABOVE_RIDGE mm above the
# ridge's middle (region.BROW_Y): real brows sit on the supraorbital rim, their lower edge about
# at the top of the ridge's rise (a choice: no published brow figures)
BROW_BELOW_RIDGE, BROW_ABOVE_RIDGE = 0.5 * BROW_WIDTH, 9.0  # mm


@dataclass
class SkinFeatures:
    """Skin landmarks in the left eye's (x, y) frame, mm (the skin uv's frame).

    upper_margin, lower_margin, crease : (k, 2) polylines, medial -> lateral
    medial_canthus, lateral_canthus : (2,)
    brow_low, brow_high : y (mm) of the band the brow hairs grow in
    """

    upper_margin: np.ndarray
    lower_margin: np.ndarray
    crease: np.ndarray
    medial_canthus: np.ndarray
    lateral_canthus: np.ndarray
    brow_low: float
    brow_high: float
    span: float = SKIN_UV_SPAN


def skin_features(eye, *, samples=200):
    """SkinFeatures of a procedural EyeRegion; None for a registered mesh (its uv, if any,
    is not the planar one)."""
    m = eye.morphology
    if m is None or eye.source != "procedural":
        return None
    t = np.linspace(0.0, 1.0, samples)
    upper, lower = fissure_outline(m, t)
    # the crease as region._skin_lid draws it: fixed in the face above the open-eye margin
    open_upper, _ = fissure_outline(m.replace(aperture=1.0), t)
    crease = open_upper + np.stack([np.zeros_like(t), CREASE_RISE * np.sin(np.pi * t) ** 0.6 + CREASE_OFFSET], 1)
    return SkinFeatures(upper_margin=upper, lower_margin=lower, crease=crease, medial_canthus=lower[0].copy(),
                        lateral_canthus=lower[-1].copy(), brow_low=BROW_Y - BROW_BELOW_RIDGE,
                        brow_high=BROW_Y + BROW_ABOVE_RIDGE)


def to_uv(xy, span=SKIN_UV_SPAN):
    """Skin uv of left-eye-frame points (..., 2) mm."""
    return np.asarray(xy, dtype=np.float64) / span + 0.5
