import json

import pytest

from lashgen.errors import LashgenError
from lashgen.reconstruct.settings import ReconstructSettings


def test_defaults_are_the_papers_values():
    s = ReconstructSettings()
    assert (s.cone_2d_deg, s.seed_rejection_px, s.max_angle_diff_deg) == (36.0, 10.0, 40.0)
    assert (s.confidence_k, s.min_confidence) == (150, 0.2)
    assert (s.cone_3d_length_mm, s.cone_3d_deg, s.seed_rejection_mm, s.min_candidates) == (0.7, 13.5, 0.2, 3)
    assert (s.min_length_mm, s.max_root_distance_mm, s.extend_threshold, s.duplicate_mm) == (2.0, 8.0, 0.4, 0.1)


def test_file_round_trip_and_errors(tmp_path):
    p = tmp_path / "s.json"
    p.write_text(json.dumps({"version": 1, "confidence_k": 50, "cone_3d_deg": 20}))
    s = ReconstructSettings.load(p)
    assert s.confidence_k == 50 and s.cone_3d_deg == 20.0
    assert ReconstructSettings.from_dict(s.to_dict()) == s
    for bad, word in (({"cone_3d_deg": 500}, "cone_3d_deg"), ({"nope": 1}, "unknown"),
                      ({"confidence_k": 1.5}, "integer"), ({"version": 9}, "version")):
        p.write_text(json.dumps(bad))
        with pytest.raises(LashgenError, match=word) as e:
            ReconstructSettings.load(p)
        assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_pixel_sizes_scale_with_the_view_width():
    s = ReconstructSettings()
    assert s.pixel_scale(2048) == 1.0 and s.pixel_scale(1024) == 0.5
    assert s.gabor(1024)["sigma"] == pytest.approx(s.gabor_sigma / 2)
