"""Settings of the reconstruction: one typed, validated dataclass, the seed paper's values
as defaults (sections 3.3-3.5), loadable from a JSON file (``--settings FILE``).

A settings file is a JSON object ``{"version": 1, <field>: <value>, ...}`` holding any
subset of the fields; unknown fields, wrong types and values outside the allowed range
are one-line errors naming the file, the field and the range.
"""

from dataclasses import dataclass, asdict

from lashgen.fileio import read_json
from lashgen.settings import SETTINGS_VERSION, check, from_dict, setting


def _f(default, lo, hi, doc):
    return setting(default, lo, hi, help=doc, option=False)


@dataclass(frozen=True)
class ReconstructSettings:
    # pixel sizes below are at the native 2048 px image width and scale with a view's width
    # -- region of interest -----------------------------------------------------------
    roi_margin_mm: float = _f(14.0, 0.0, 50.0, "mm around the implantation areas where lashes can be")
    # -- probability maps (builtin fallback: Gabor hair map) --------------------------
    hair_map_gain: float = _f(1.5, 0.1, 20.0, "hair map = gain x (response - median) / (99.5th percentile - median)")
    # -- orientation (seed 3.3; Gabor bank on the probability map) ---------------------
    gabor_orientations: int = _f(24, 4, 180, "orientations of the Gabor bank")
    gabor_sigma: float = _f(2.5, 0.5, 10.0, "px, Gaussian envelope")
    gabor_lambda: float = _f(8.0, 2.0, 40.0, "px, wavelength")
    gabor_gamma: float = _f(0.5, 0.1, 2.0, "aspect ratio of the envelope")
    # -- 2D growing (seed 3.3 after Beeler 2012) --------------------------------------
    cone_2d_deg: float = _f(36.0, 1.0, 120.0, "deg, full aperture of the 2D growing cone (seed: 36)")
    step_2d_px: float = _f(3.0, 0.5, 20.0, "px, 2D growing step")
    min_prob_2d: float = _f(0.25, 0.0, 1.0, "probability below which a 2D lash stops")
    seed_prob_2d: float = _f(0.5, 0.0, 1.0, "least probability (and orientation confidence) of a 2D seed")
    seed_rejection_px: float = _f(10.0, 0.0, 100.0, "px, first pass: no seed this close to a 2D lash (seed: 10)")
    second_pass_seeds: float = _f(1.0, 0.0, 10.0, "second pass (no rejection): seeds, as a multiple of the first")
    max_angle_diff_deg: float = _f(40.0, 0.0, 90.0, "deg, 2D lashes whose mean difference from the orientation "
                                                    "map exceeds this are discarded (seed: 40)")
    min_length_2d_px: float = _f(12.0, 0.0, 1000.0, "px, shorter 2D lashes are discarded")
    max_steps_2d: int = _f(400, 1, 10000, "steps per direction of a 2D lash")
    # -- 3D segment matching (seed 3.4) ------------------------------------------------
    segment_cell_px: float = _f(8.0, 1.0, 50.0, "px, one 2D segment per cell and orientation bin is matched")
    depth_step_mm: float = _f(0.15, 0.005, 2.0, "mm, coarse depth sweep along each segment's ray")
    depth_refine_mm: float = _f(0.02, 0.001, 0.5, "mm, fine depth sweep around the best coarse depths")
    match_views: float = _f(0.6, 0.0, 1.0, "share of the other views (the best) whose maps a match is scored on")
    min_match_score: float = _f(0.5, 0.0, 1.0, "least matching score of a 3D segment")
    segment_mm: float = _f(0.3, 0.01, 5.0, "mm, length of the 3D segment checked on the maps")
    max_orientation_error_deg: float = _f(15.0, 0.0, 90.0, "deg, largest mean error of a 3D segment's projected "
                                                           "direction vs the orientation maps")
    # -- cross-view support: each point found again from another reference view ------------
    min_view_support: int = _f(1, 0, 11, "other reference views that must find a point again (0: no check)")
    support_radius_mm: float = _f(0.3, 0.01, 5.0, "mm, how far along a lash the point found again may lie "
                                                  "(at least support_radius_px pixels)")
    support_radius_px: float = _f(10.0, 0.0, 100.0, "px of the views at the lashes' depth, the least radius")
    support_offset_mm: float = _f(0.05, 0.001, 1.0, "mm, how far off the point's line it may lie "
                                                   "(at least support_offset_px pixels)")
    support_offset_px: float = _f(1.5, 0.0, 20.0, "px of the views at the lashes' depth, the least offset")
    # -- confidence (seed eqs. 1-2) --------------------------------------------------------
    confidence_k: int = _f(150, 1, 2000, "neighbours of the confidence (seed: 150)")
    min_confidence: float = _f(0.2, 0.0, 1.0, "points below this confidence are dropped (seed: 0.2)")
    # -- 3D growing (seed 3.5) ------------------------------------------------------------
    cone_3d_length_mm: float = _f(0.7, 0.05, 10.0, "mm, length of the 3D growing cone (seed: 0.7)")
    cone_3d_deg: float = _f(13.5, 0.5, 90.0, "deg, full aperture of the 3D growing cone (seed: 13.5)")
    seed_rejection_mm: float = _f(0.2, 0.0, 5.0, "mm, no 3D seed this close to a grown lash (seed: 0.2)")
    min_candidates: int = _f(3, 1, 1000, "a 3D lash grows while its cone holds at least this many points (seed: 3)")
    # -- filters (seed 3.5) ---------------------------------------------------------------
    link_gap_mm: float = _f(0.0, 0.0, 5.0, "mm, fragments whose ends are this close (directions agreeing) are "
                                          "joined before the length filter (0: off)")
    link_angle_deg: float = _f(20.0, 0.0, 90.0, "deg, largest angle between a joined pair's end directions and gap")
    min_seed_length_mm: float = _f(1.0, 0.0, 50.0, "mm, shorter grown lashes are removed before their ends grow "
                                                 "through the maps (seed: 2, the length filter before the end growing; "
                                                 "1 won on held-out captures, docs/reconstruct.md)")
    min_length_mm: float = _f(2.0, 0.0, 50.0, "mm, lashes shorter than this after the end growing are removed "
                                            "(seed: 2)")
    max_root_distance_mm: float = _f(8.0, 0.0, 50.0, "mm, lashes rooted farther from the lid edges are removed "
                                                     "(seed: 8)")
    extend_threshold: float = _f(0.4, 0.0, 1.0, "ends grow on while the maps' mean value exceeds this (seed: 0.4)")
    extend_tip_threshold: float = _f(0.3, 0.0, 1.0, "tip ends grow on while the maps' mean value exceeds this "
                                                  "(seed: 0.4, as every end; a tip tapers, docs/reconstruct.md)")
    extend_step_mm: float = _f(0.2, 0.01, 5.0, "mm, length of one end-growing step")
    extend_cone_deg: float = _f(20.0, 0.0, 90.0, "deg, full aperture of the end-growing candidates")
    extend_views: float = _f(1.0, 0.0, 1.0, "share of the views (the best) whose mean scores an end-growing "
                                          "candidate (1: all views, as the seed)")
    root_stop: int = _f(1, 0, 1, "1: a root end grows through the maps only while it comes closer to the "
                                 "implantation areas (0: as the seed, no such stop)")
    max_extend_mm: float = _f(6.0, 0.0, 50.0, "mm, most an end grows through the maps")
    duplicate_mm: float = _f(0.1, 0.0, 5.0, "mm, of two lashes closer than this on average the shorter goes "
                                            "(seed: 0.1)")
    output_spacing_mm: float = _f(0.2, 0.01, 5.0, "mm, spacing of the written strands' points")

    def __post_init__(self):
        check(self)

    def pixel_scale(self, width):
        """Factor on the pixel sizes for a view ``width`` px wide (native: 2048)."""
        return float(width) / 2048.0

    def gabor(self, width):
        """Gabor bank keywords for a view ``width`` px wide."""
        k = self.pixel_scale(width)
        return dict(orientations=self.gabor_orientations, sigma=max(1.0, self.gabor_sigma * k),
                    lambd=max(3.0, self.gabor_lambda * k), gamma=self.gabor_gamma)

    def to_dict(self):
        return {"version": SETTINGS_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, data, *, source="settings"):
        return from_dict(cls, data, source=source, what="reconstruction settings")

    @classmethod
    def load(cls, path):
        if path is None:
            return cls()
        return cls.from_dict(read_json(path, what="reconstruction settings"), source=str(path))
