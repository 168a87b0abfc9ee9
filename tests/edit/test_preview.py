"""The preview worker (Mitsuba in a separate process). Slow: it starts Mitsuba."""

import numpy as np
import pytest

from lashgen.edit.preview import PASSES, PreviewRenderer
from lashgen.eye import default_eye
from lashgen.model import default_params


@pytest.mark.slow
def test_the_preview_refines_and_a_newer_job_replaces_the_running_one():
    preview = PreviewRenderer(size=(48, 36), variant="llvm_ad_rgb")
    try:
        params = default_params().to_dict()
        preview.submit(0, params, 0, 0, default_eye())
        img, err = preview.wait(-1, 0, timeout=600)
        assert err is None and img["version"] == 0 and img["spp"] == PASSES[0]
        preview.submit(1, params, 5, 0, None)  # same eye: not sent again
        seen = []
        spp = 0
        while spp < sum(PASSES):
            img, err = preview.wait(1, spp, timeout=300)
            assert err is None and img is not None
            seen.append((img["version"], img["spp"]))
            spp = img["spp"] if img["version"] == 1 else 0
        assert seen[-1] == (1, sum(PASSES))
        # once version 1 is shown, version 0 never comes back
        first = next(i for i, (v, _) in enumerate(seen) if v == 1)
        assert all(v == 1 for v, _ in seen[first:])
        # refinement passes grow: 1, 4, 16, 64, 128 spp
        counts = [s for _, s in seen[first:]]
        assert counts == sorted(set(counts)) and set(counts) <= set(np.cumsum(PASSES).tolist())
        import cv2

        png = cv2.imdecode(np.frombuffer(img["png"], np.uint8), cv2.IMREAD_COLOR)
        assert png.shape == (36, 48, 3) and png.mean() > 5  # a lit image, not black
    finally:
        preview.close()
    assert not preview.process.is_alive()
