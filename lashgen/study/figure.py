"""The closed-loop study's figure: per lid and profile, the generating prior's mean and its
population band (mean +- 2 subject sd), the people's true mean with its 95 % bootstrap band,
and the recovered (fitted) mean with its band."""

import io

import numpy as np

from lashgen.fileio import atomic_write_bytes
from lashgen.model.params import UNITS
from lashgen.model.profiles import KNOTS

PANELS = ("density", "length", "curvature", "pitch", "thickness", "eumelanin")
LASH_PROFILES = ("thickness", "eumelanin")  # along the lash, root -> tip; the rest along the lid


def profiles_figure(prior, path, *, panels=PANELS, dpi=110):
    """Write the figure of a study report's ``prior`` comparison to ``path`` (PNG)."""
    from matplotlib.figure import Figure  # the Figure API draws without a display

    lids = list(prior)
    fig = Figure(figsize=(3.0 * len(panels), 2.6 * len(lids)), layout="constrained")
    axes = np.atleast_2d(fig.subplots(len(lids), len(panels)))
    for r, lid in enumerate(lids):
        for c, name in enumerate(panels):
            ax, e = axes[r, c], prior[lid][name]
            band = np.array(e["generating_band"])
            ax.fill_between(KNOTS, band[0], band[1], color="0.85", label="generating: mean +- 2 subject sd")
            ax.plot(KNOTS, e["generating"], color="k", lw=1.5, label="generating mean")
            lo, hi = np.array(e["truth_band"])
            ax.fill_between(KNOTS, lo, hi, color="tab:blue", alpha=0.2, label="the people's true mean: 95 % band")
            ax.plot(KNOTS, e["truth"], color="tab:blue", lw=1, ls="--", label="the people's true mean")
            lo, hi = np.array(e["fitted_band"])
            ax.fill_between(KNOTS, lo, hi, color="tab:orange", alpha=0.3, label="recovered: 95 % band")
            ax.plot(KNOTS, e["fitted"], color="tab:orange", lw=1.5, label="recovered mean")
            unit = UNITS.get(name, "").split(",")[0]
            missed = e["status"] == "missed"
            ax.set_title(f"{lid} {name}" + ("" if e["status"] == "recovered" else f" ({e['status']})"), fontsize=9,
                         color="tab:red" if missed else "k")
            ax.set_xlabel("along the lash" if name in LASH_PROFILES else "u (inner -> outer corner)", fontsize=8)
            ax.set_ylabel(unit, fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=6, loc="best")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    atomic_write_bytes(path, buf.getvalue())
    return path
