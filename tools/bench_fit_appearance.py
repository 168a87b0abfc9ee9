"""Benchmark and accuracy of ``lashgen fit-appearance`` on synthetic captures with truth.

    python tools/bench_fit_appearance.py --capture DIR [--model diffuse] [--views cam05 cam06]
        [--iterations 30] [--spp 8] [--background inpaint|true] [--resolution WxH]
    python tools/bench_fit_appearance.py --make DIR --resolution 640x480 --model diffuse --seed 1
        [--backgrounds]  (renders the capture first, then fits it)

Scores against truth.json (never read by the fit): per-lash mean radius relative error
(median, 90th percentile), colour error (diffuse: mean linear-RGB albedo difference; hair:
relative eumelanin / pheomelanin error), over the lashes seen by at least one view;
residual vs Monte Carlo noise floor; wall time, and one iteration vs one forward render of
the same pixels at the same spp.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np


def score(result, truth):
    lashes = truth["lashes"]
    r_true = np.array([l["params"]["thickness"] for l in lashes])
    seen = result.seen.any(axis=0)
    rel = np.abs(result.radius.mean(1) / r_true.mean(1) - 1)[seen]
    out = {"lashes": int(len(lashes)), "seen": int(seen.sum()),
           "radius_rel_err_median": float(np.median(rel)), "radius_rel_err_p90": float(np.percentile(rel, 90))}
    if result.albedo is not None:
        a_true = np.array([l["params"]["albedo"] for l in lashes])  # (n, 6, 3)
        err = np.abs(result.albedo.mean(1) - a_true.mean(1)).mean(1)[seen]
        out.update(albedo_err_median=float(np.median(err)), albedo_err_p90=float(np.percentile(err, 90)))
    if result.melanin is not None:
        eu = np.array([l["params"]["eumelanin"] for l in lashes]).mean(1)
        ph = np.array([l["params"]["pheomelanin"] for l in lashes]).mean(1)
        e1 = np.abs(result.melanin[..., 0].mean(1) / eu - 1)[seen]
        e2 = np.abs(result.melanin[..., 1].mean(1) / ph - 1)[seen]
        tot = result.melanin.sum(-1).mean(1)
        e3 = np.abs(tot / (eu + ph) - 1)[seen]
        out.update(eumelanin_rel_err_median=float(np.median(e1)), eumelanin_rel_err_p90=float(np.percentile(e1, 90)),
                   pheomelanin_rel_err_median=float(np.median(e2)), melanin_total_rel_err_median=float(np.median(e3)),
                   melanin_total_rel_err_p90=float(np.percentile(e3, 90)),
                   eumelanin_fitted_over_true_median=float(np.median((result.melanin[..., 0].mean(1) / eu)[seen])))
    return out


def main():
    from lashgen.appearance.fit import AppearanceSettings

    d = AppearanceSettings()  # defaults: the fit's own (what `lashgen fit-appearance` runs)
    ap = argparse.ArgumentParser()
    ap.add_argument("--capture")
    ap.add_argument("--make")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--model", default="diffuse")
    ap.add_argument("--views", nargs="*")
    ap.add_argument("--iterations", type=int, default=d.iterations)
    ap.add_argument("--spp", type=int, default=d.spp)
    ap.add_argument("--capture-spp", type=int, default=64)
    ap.add_argument("--views-per-iteration", type=int, default=0)
    ap.add_argument("--edge-samples", type=int, default=d.edge_samples)
    ap.add_argument("--pixel-fraction", type=float, default=d.pixel_fraction)
    ap.add_argument("--background", default="inpaint")
    ap.add_argument("--resolution")
    ap.add_argument("--json", help="append the result to this JSON list file")
    ap.add_argument("--dump", help="save fitted and true profiles to this .npz")
    ap.add_argument("--no-shadows", action="store_true", help="inpainted backgrounds without lash shadows")
    ap.add_argument("--shadow-updates", type=int, default=d.shadow_updates)
    ap.add_argument("--at-truth", action="store_true",
                    help="also score the true radii and colours with the same backgrounds (the best residual)")
    ap.add_argument("--shadow-spp", type=int, default=d.shadow_spp)
    ap.add_argument("--backgrounds", action="store_true", help="with --make: also render true backgrounds")
    ap.add_argument("--pheomelanin-ratio", default="0.1", help="hair model: fixed pheomelanin / eumelanin, or free")
    ap.add_argument("--indirect", choices=["auto", "photo", "grey"], default="auto",
                    help="light from the eye onto the lashes: read off the photos, path traced off a grey eye, "
                         "or the model's default (photo for hair, grey for diffuse)")
    ap.add_argument("--colour-beta1", type=float, help="Adam momentum on the colours (default: the model's)")
    ap.add_argument("--no-levels", action="store_true", help="hair: every melanin control point on its own")
    args = ap.parse_args()
    res = tuple(int(x) for x in args.resolution.split("x")) if args.resolution else None
    if args.make:
        from lashgen.capture.run import run_capture

        t = time.time()
        run_capture(args.make, seed=args.seed, resolution=res, spp=args.capture_spp, lash_model=args.model,
                    views=args.views, backgrounds=args.backgrounds, repeats=True)
        print(f"capture rendered in {time.time() - t:.0f} s")
        args.capture = args.make
        res = None
    from lashgen.appearance.fit import parse_pheomelanin_ratio
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance

    s = AppearanceSettings(model=args.model, iterations=args.iterations, spp=args.spp, views=args.views,
                           views_per_iteration=args.views_per_iteration, resolution=res,
                           edge_samples=args.edge_samples, background=args.background,
                           pixel_fraction=args.pixel_fraction, shadows=not args.no_shadows,
                           shadow_updates=args.shadow_updates, shadow_spp=args.shadow_spp,
                           melanin_levels=not args.no_levels, colour_beta1=args.colour_beta1,
                           photo_indirect={"auto": None, "photo": True, "grey": False}[args.indirect],
                           pheomelanin_ratio=parse_pheomelanin_ratio(args.pheomelanin_ratio))
    result = fit_appearance(args.capture, settings=s)
    truth = json.loads((Path(args.capture) / "truth.json").read_text())
    out = score(result, truth)
    rep = result.report
    its = [h["seconds"] for h in rep["history"]]
    out.update(colour_beta1=s.colour_beta1, melanin_levels=s.melanin_levels, photo_indirect=s.photo_indirect,
               pheomelanin_ratio=args.pheomelanin_ratio, model=args.model, views=len(rep["views"]),
               background=args.background, iterations=args.iterations,
               spp=args.spp, resolution=rep["resolution"], loss=rep["loss"], noise_floor=rep["noise_floor"],
               shadows=rep.get("shadows"), shadow_seconds=rep.get("shadow_seconds"), pixel_fraction=args.pixel_fraction,
               views_per_iteration=args.views_per_iteration,
               photo_noise_floor=rep.get("photo_noise_floor"), floor=rep["floor"], floor_kind=rep["floor_kind"],
               loss_over_floor=rep["loss_over_floor"], loss_over_renderer_floor=rep["loss_over_renderer_floor"],
               seconds=rep["seconds"],
               seconds_per_iteration=float(np.median(its)) if its else 0.0)
    if rep["history"] and "melanin_level" in rep["history"][0]:
        out["melanin_level_history"] = [[round(x, 3) for x in h["melanin_level"]] for h in rep["history"]]
    # one forward render of the same pixels at the same spp, for the iteration-cost ratio
    out["forward_seconds"] = rep.get("forward_seconds")
    if out["forward_seconds"]:
        out["iteration_over_forward"] = out["seconds_per_iteration"] / out["forward_seconds"]
    if args.at_truth:
        lashes = truth["lashes"]
        r_true = np.array([l["params"]["thickness"] for l in lashes])
        if args.model == "diffuse":
            c_true = np.array([l["params"]["albedo"] for l in lashes])
        else:
            c_true = np.stack([np.array([l["params"]["eumelanin"] for l in lashes]),
                               np.array([l["params"]["pheomelanin"] for l in lashes])], -1)
        s.iterations = 0
        at = fit_appearance(args.capture, settings=s, initial=(r_true, c_true), quiet=True).report
        out.update(loss_at_truth=at["loss"], noise_floor_at_truth=at["noise_floor"],
                   loss_at_truth_over_floor=at["loss_over_floor"], loss_over_loss_at_truth=rep["loss"] / at["loss"])
    print(json.dumps(out, indent=1))
    if args.dump:
        lashes = truth["lashes"]
        np.savez(args.dump, radius=result.radius, albedo=result.albedo if result.albedo is not None else 0,
                 melanin=result.melanin if result.melanin is not None else 0, seen=result.seen,
                 radius_true=np.array([l["params"]["thickness"] for l in lashes]),
                 albedo_true=np.array([l["params"]["albedo"] for l in lashes]),
                 melanin_true=np.stack([np.array([l["params"]["eumelanin"] for l in lashes]),
                                        np.array([l["params"]["pheomelanin"] for l in lashes])], -1),
                 view_albedo=result.view_albedo if result.view_albedo is not None else 0)
    if args.json:
        p = Path(args.json)
        old = json.loads(p.read_text()) if p.exists() else []
        p.write_text(json.dumps(old + [out], indent=1) + "\n")


if __name__ == "__main__":
    main()
