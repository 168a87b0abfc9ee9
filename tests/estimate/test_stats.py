"""Descriptive statistics: per-lash CSV and the Figure-19 style plots
(lashgen/estimate/stats.py)."""

import csv
import io

import numpy as np
import pytest

from lashgen.estimate.lashfit import fit_strands
from lashgen.estimate.stats import CSV_COLUMNS, csv_text, figure, save_figure, spline_band
from lashgen.model import Strands, sample_lashes


@pytest.fixture(scope="module")
def fits(eye, people):
    return [fit_strands(Strands.from_lashset(sample_lashes(p, eye, i), samples=12, appearance=False), eye)
            for i, p in enumerate(people)]


def test_csv_has_one_row_per_lash_with_its_values(fits):
    text = csv_text(fits, ["a", "b", "c"])
    rows = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == sum(len(f) for f in fits)
    first_b = next(i for i, r in enumerate(rows) if r["subject"] == "b")
    assert first_b == len(fits[0])
    r = rows[first_b]
    f = fits[1]
    assert r["eyelid"] == ("upper" if f.eyelid[0] == 0 else "lower")
    for name in ("u", "v", "length", "curvature", "yaw", "pitch", "roll"):
        assert float(r[name]) == pytest.approx(getattr(f, name)[0], rel=1e-5, abs=1e-9)
    assert float(r["fit_residual_mm"]) == pytest.approx(f.rms[0], rel=1e-5, abs=1e-12)


def test_spline_band_follows_mean_and_sd():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, 4000)
    y = 5 + 3 * x ** 2 + rng.normal(0, 0.5 + x, len(x))
    grid = np.linspace(0.05, 0.95, 19)
    mean, sd = spline_band(x, y, grid)
    assert np.abs(mean - (5 + 3 * grid ** 2)).max() < 0.15
    assert np.abs(sd - (0.5 + grid)).max() < 0.15
    m2, s2 = spline_band(x[:5], y[:5], grid)  # few points: a straight line, no error
    assert np.isfinite(m2).all() and np.isfinite(s2).all()


def test_figure_has_every_panel_and_is_written(tmp_path, fits):
    fig = figure(fits, ["a", "b", "c"])
    axes = fig.axes
    assert len(axes) == 16
    titles = [ax.get_title(loc="left") for ax in axes]
    for name in ("root density", "density x count", "upper length", "lower length", "upper curvature",
                 "lower curvature", "upper roll", "lower roll", "upper pitch", "lower pitch", "upper yaw", "lower yaw"):
        assert any(name in t for t in titles), name
    upper_length = axes[[i for i, t in enumerate(titles) if "upper length" in t][0]]
    # one scatter per subject plus the sd band; the mean curve is blue on the upper lid
    assert len(upper_length.collections) == 3 + 1
    assert upper_length.lines[-1].get_color() == "tab:blue"
    png, pdf = save_figure(fig, tmp_path / "fig", dpi=40)
    assert png.read_bytes()[:4] == b"\x89PNG" and pdf.read_bytes()[:4] == b"%PDF"
