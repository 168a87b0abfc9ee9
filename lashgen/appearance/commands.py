"""CLI command ``lashgen fit-appearance``; ``register`` adds it."""

from pathlib import Path
import sys

from lashgen.fileio import check_output_path, output_lock
from lashgen.model.params import LASH_MODELS
from lashgen.validate import count_option, image_size, integer_option, number_option, seed_option


def cmd_fit_appearance(args):
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance, parse_pheomelanin_ratio, write_result

    given = {"iterations": args.iterations, "spp": args.spp, "edge_samples": args.edge_samples,
             "pixel_fraction": args.pixel_fraction, "shadow_updates": args.shadow_updates}
    settings = AppearanceSettings(model=args.model, views=args.views, views_per_iteration=args.views_per_iteration,
                                  resolution=image_size(args.resolution, "--resolution") if args.resolution else None,
                                  background=args.background, seed=args.seed, shadows=not args.no_shadows,
                                  pheomelanin_ratio=parse_pheomelanin_ratio(args.pheomelanin_ratio),
                                  **{k: v for k, v in given.items() if v is not None})
    strands = args.strands or str(Path(args.capture) / "strands.json")
    with output_lock(check_output_path(args.out)):  # one run at a time writes this fit and its report
        result = fit_appearance(args.capture, strands_path=strands, settings=settings, quiet=args.quiet)
        report = write_result(result, strands, args.out, report_path=args.report)
    rep = result.report
    print(f"wrote {args.out} and {report}: {rep['lashes']} lashes, loss {rep['loss']:.5f} "
          f"({rep['loss_over_floor']:.2f}x the noise floor) in {rep['seconds']:.0f} s", file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``fit-appearance`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("fit-appearance", help="fit lash radius and colour profiles to a capture's photos")
    sp.add_argument("capture", help="capture folder (capture.json, views, strands.json)")
    sp.add_argument("--out", required=True, help="output strands file with radius and colour per point")
    sp.add_argument("--strands", help="lash geometry (default: CAPTURE/strands.json)")
    sp.add_argument("--report", help="per-view report (default: <out stem>.report.json)")
    sp.add_argument("--model", choices=LASH_MODELS, default="diffuse",
                    help="diffuse: albedo per view, darkest views kept; hair: melanin of Mitsuba's hair BSDF")
    sp.add_argument("--views", nargs="*", help="view names to use (default: all)")
    sp.add_argument("--views-per-iteration", type=integer_option(0), default=0, help="views sampled per iteration (0: all)")
    # defaults: AppearanceSettings', the settings docs/fit-appearance.md measured (accuracy and time)
    sp.add_argument("--iterations", type=integer_option(0), help="Adam iterations (default 30; more: better melanin, slower)")
    sp.add_argument("--spp", type=count_option, help="samples per pixel per iteration (default 8)")
    sp.add_argument("--resolution", help="WIDTHxHEIGHT to fit at (default: the photos' own)")
    sp.add_argument("--edge-samples", type=count_option, help="radius-gradient samples per lash segment (default 150)")
    sp.add_argument("--pixel-fraction", type=number_option(0.0, 1.0),
                    help="share of each view's lash pixels rendered per iteration (default 0.1; 1: all, slower)")
    sp.add_argument("--background", choices=["inpaint", "true"], default="inpaint",
                    help="inpaint the lashes out (default) or use truth/background_<view>.exr")
    sp.add_argument("--no-shadows", action="store_true",
                    help="do not darken inpainted backgrounds by the lashes' shadows (rendered on the eye mesh)")
    sp.add_argument("--shadow-updates", type=integer_option(0),
                    help="times the lash shadows are re-rendered from the current radii (default 2)")
    sp.add_argument("--pheomelanin-ratio", default="0.1",
                    help="hair model: pheomelanin held at this multiple of eumelanin (default 0.1), or 'free'")
    sp.add_argument("--seed", type=seed_option, default=0)
    sp.add_argument("--quiet", action="store_true")
    sp.set_defaults(func=cmd_fit_appearance)
