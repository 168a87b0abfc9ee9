"""Parameter files of the seed paper's challenging cases (its Fig. 12) for
``lashgen capture --params``: very short lashes, light-coloured lashes and recessed
lashes, each a change of one base individual (``default_prior().random_person`` of
--seed); and the capture seed with the darkest skin among --dark-seeds (a capture's skin
tone is drawn from its seed, see capture.run.capture_look).

    python tools/make_challenging.py --seed 4 --out scenes/challenging
"""

import argparse
from pathlib import Path

import numpy as np

from lashgen.fileio import write_json
from lashgen.model import default_prior
from lashgen.seeds import stream


def scaled(profile, factor=None, offset=None, value=None):
    m = np.asarray(profile["mean"], dtype=float)
    if value is not None:
        m = np.full_like(m, value)
    if factor is not None:
        m = m * factor
    if offset is not None:
        m = m + offset
    return {"mean": [float(f"{x:.6g}") for x in m], "std": profile["std"]}


def cases(base):
    """{name: parameter dict} of the challenging cases made from ``base`` (a person dict)."""
    out = {}
    short = {lid: dict(base[lid]) for lid in ("upper", "lower")}
    for lid in short:  # very short: a third of the length (2-3 mm lashes), a tighter spread
        short[lid]["length"] = scaled(base[lid]["length"], factor=0.35)
        short[lid]["length"]["std"] = [float(f"{x * 0.35:.6g}") for x in base[lid]["length"]["std"]]
    out["short"] = short
    light = {lid: dict(base[lid]) for lid in ("upper", "lower")}
    for lid in light:  # light blond lashes: little eumelanin, some pheomelanin, pale albedo
        light[lid]["eumelanin"] = scaled(base[lid]["eumelanin"], value=0.25)
        light[lid]["pheomelanin"] = scaled(base[lid]["pheomelanin"], value=0.35)
        for c, v in (("albedo_r", 0.55), ("albedo_g", 0.45), ("albedo_b", 0.3)):
            light[lid][c] = scaled(base[lid][c], value=v)
    out["light"] = light
    rec = {lid: dict(base[lid]) for lid in ("upper", "lower")}
    for lid in rec:  # recessed: rooted deeper behind the lid margin, lying close to the lid
        rec[lid]["v"] = scaled(base[lid]["v"], offset=0.8)
        rec[lid]["pitch"] = scaled(base[lid]["pitch"], offset=-20.0)
        rec[lid]["length"] = scaled(base[lid]["length"], factor=0.8)
    out["recessed"] = rec
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--out", default="scenes/challenging")
    ap.add_argument("--dark-seeds", type=int, nargs=2, default=[100, 300])
    a = ap.parse_args()
    base = default_prior().random_person(stream(a.seed, "capture.person")).to_dict()
    out = Path(a.out)
    for name, params in cases(base).items():
        write_json(out / f"{name}.params.json", {"version": base.get("version", 1), **params})
        print(f"wrote {out / f'{name}.params.json'}")
    tones = [(stream(s, "capture.look").uniform(0, 0.8), s) for s in range(*a.dark_seeds)]
    tone, seed = max(tones)
    print(f"darkest skin: capture seed {seed} (skin tone {tone:.3f} of 0..0.8)")


if __name__ == "__main__":
    main()
