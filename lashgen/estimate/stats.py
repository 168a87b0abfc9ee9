"""Descriptive statistics of fitted lashes, as the paper's Figure 19 (Appendix A).

Per eyelid: root density along the lid (KDE, and KDE x lash count; the lower lid
reflected below the axis), and for every lash parameter the per-lash values scattered
along the lid, one colour per subject, with the mean curve (least-squares cubic spline
through the points) and a +- 1 sd band (the square root of the same spline fitted to the
squared centred values). Upper lid in blue, lower in red. Also a CSV of the per-lash
values.

matplotlib is imported lazily, with the Agg backend (no display needed).
"""

import csv
import io

import numpy as np

from lashgen.estimate.setparams import BANDWIDTH, kde_density
from lashgen.model.params import LIDS, UNITS

LID_COLOURS = {"upper": "tab:blue", "lower": "tab:red"}
CSV_COLUMNS = ("subject", "eyelid", "u", "v", "length", "curvature", "yaw", "pitch", "roll", "fit_residual_mm")
# panel rows of the figure: (parameter, label)
PANELS = (("length", "length (mm)"), ("curvature", "curvature (deg/mm)"), ("v", "v (mm from the eyeball)"),
          ("roll", "roll / curl (deg)"), ("pitch", "pitch / lift (deg)"), ("yaw", "yaw / siding (deg)"),
          ("rms", "fit residual (mm)"))


def lash_table(fits, subjects):
    """Columns (CSV_COLUMNS -> (N,) array) of every fitted lash of every subject."""
    cols = {"subject": np.concatenate([np.full(len(f), str(s), dtype=object) for f, s in zip(fits, subjects)]),
            "eyelid": np.concatenate([np.asarray(LIDS, dtype=object)[f.eyelid.astype(int)] for f in fits])}
    for c in CSV_COLUMNS[2:]:
        cols[c] = np.concatenate([getattr(f, "rms" if c == "fit_residual_mm" else c) for f in fits])
    return cols


def csv_text(fits, subjects):
    """CSV of the per-lash values (one row per lash, CSV_COLUMNS)."""
    cols = lash_table(fits, subjects)
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    numbers = np.char.mod("%.6g", np.column_stack([cols[c] for c in CSV_COLUMNS[2:]]).astype(np.float64))
    w.writerows(np.column_stack([cols["subject"], cols["eyelid"], numbers]).tolist())
    return out.getvalue()


def spline_band(x, y, grid):
    """Mean curve and sd band of scattered points: a least-squares cubic spline through
    them and the square root of the same spline through the squared centred values.
    Interior knots sit at quantiles of x (each span holds data); few points fall back to
    a straight line. x, y (n,), grid (m,) -> mean (m,), sd (m,)."""
    from scipy.interpolate import make_lsq_spline

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    order = np.argsort(x)
    x, y = x[order], y[order]
    n_inner = int(np.clip(len(x) // 50, 0, 3))

    def fit(values):
        if len(np.unique(x)) >= 8:
            inner = np.quantile(x, np.linspace(0, 1, n_inner + 2)[1:-1]) if n_inner else np.empty(0)
            knots = np.concatenate([[x[0]] * 4, inner, [x[-1]] * 4])
            try:
                return make_lsq_spline(x, values, knots, k=3)(np.clip(grid, x[0], x[-1]))
            except (ValueError, np.linalg.LinAlgError):
                pass
        coef = np.polyfit(x, values, 1) if len(np.unique(x)) >= 2 else [0.0, float(np.mean(values))]
        return np.polyval(coef, grid)

    mean = fit(y)
    centred = (y - np.interp(x, grid, mean)) ** 2
    return mean, np.sqrt(np.maximum(fit(centred), 0.0))


def subject_colours(n):
    """n distinct dot colours (RGBA)."""
    import matplotlib

    cmap = matplotlib.colormaps["tab10" if n <= 10 else "turbo"]
    return [cmap(i if n <= 10 else i / max(n - 1, 1)) for i in range(n)]


def figure(fits, subjects, *, bandwidth=BANDWIDTH):
    """The Figure-19 style summary (matplotlib Figure, Agg canvas).

    Layout (4 x 4): a) root density (KDE, pdf) per lid, lower reflected; d) KDE x count;
    then length, curvature, v, roll, pitch, yaw and the fit residual along u, one panel
    per lid and parameter (upper: blue curve, lower: red), dots coloured by subject.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(17, 13), layout="constrained")
    axes = fig.subplots(4, 4)
    grid = np.linspace(0.0, 1.0, 201)
    colours = subject_colours(len(fits))
    letters = iter("abcdefghijklmnop")
    # density panels
    for ax, scaled in ((axes[0, 0], False), (axes[1, 0], True)):
        for li, lid in enumerate(LIDS):
            sign = 1.0 if lid == "upper" else -1.0
            curves = []
            for fit in fits:
                u = fit.u[fit.eyelid == li]
                d = kde_density(u, grid, bandwidth=bandwidth, scale=len(u) if scaled else 1.0)
                curves.append(d)
                ax.plot(grid, sign * d, color=LID_COLOURS[lid], alpha=0.25, lw=1)
            if curves:
                ax.plot(grid, sign * np.mean(curves, axis=0), color=LID_COLOURS[lid], lw=2.5, label=lid)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xlim(0, 1)
        ax.set_xlabel("relative root position u (inner -> outer corner)")
        ax.set_ylabel("KDE x count (lashes per unit u)" if scaled else "KDE (probability density)")
        ax.set_title(f"({next(letters)}) {'density x count' if scaled else 'root density'}"
                     " (lower lid reflected)", loc="left", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    # parameter panels: rows 0-1 (cols 1-3) length, curvature, v; rows 2-3 roll, pitch, yaw, rms
    slots = [(0, 1), (0, 2), (0, 3), (2, 0), (2, 1), (2, 2), (2, 3)]
    for (row, col), (name, label) in zip(slots, PANELS):
        for li, lid in enumerate(LIDS):
            ax = axes[row + li, col]
            xs, ys = [], []
            for fit, colour in zip(fits, colours):
                sel = fit.eyelid == li
                x, y = fit.u[sel], getattr(fit, name)[sel]
                ax.scatter(x, y, s=6, color=colour, alpha=0.6, linewidths=0)
                xs.append(x)
                ys.append(y)
            x, y = np.concatenate(xs), np.concatenate(ys)
            if len(x) >= 2:
                inside = grid[(grid >= x.min()) & (grid <= x.max())]  # no extrapolation
                mean, sd = spline_band(x, y, inside)
                ax.fill_between(inside, mean - sd, mean + sd, color=LID_COLOURS[lid], alpha=0.2, lw=0)
                ax.plot(inside, mean, color=LID_COLOURS[lid], lw=2.5)
            ax.set_xlim(0, 1)
            ax.set_xlabel("u")
            ax.set_ylabel(label)
            unit = UNITS.get(name, "RMS distance of the strand to its fitted lash")
            ax.set_title(f"({next(letters)}) {lid} {name}  [{len(x)} lashes]", loc="left", fontsize=10)
            ax.annotate(unit, (0.01, 0.01), xycoords="axes fraction", fontsize=6, color="0.4")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="", marker="o", color=c, label=s) for c, s in zip(colours, subjects)]
    fig.legend(handles=handles[:20], loc="outside lower center", ncol=min(len(handles), 10), fontsize=8,
               title="subjects (dots)")
    fig.suptitle(f"Fitted lashes of {len(fits)} subject(s): upper lid blue, lower lid red; "
                 f"curves: mean, bands: +- 1 sd", fontsize=12)
    return fig


def save_figure(fig, stem, *, dpi=150):
    """Write ``stem``.png (``dpi``) and ``stem``.pdf; returns both paths."""
    from pathlib import Path

    from lashgen.fileio import atomic_write_bytes

    stem = Path(stem)
    paths = []
    for ext, kw in ((".png", {"dpi": dpi}), (".pdf", {})):
        buf = io.BytesIO()
        fig.savefig(buf, format=ext[1:], **kw)
        path = stem.with_name(stem.name + ext)
        atomic_write_bytes(path, buf.getvalue())
        paths.append(path)
    return paths
