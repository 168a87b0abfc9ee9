"""CLI command ``lashgen fit-appearance``; ``register`` adds it."""

from pathlib import Path
import sys

from lashgen.fileio import check_output_path, output_lock
from lashgen.validate import image_size


def cmd_fit_appearance(args):
    from lashgen.appearance.fit import AppearanceSettings, fit_appearance, parse_pheomelanin_ratio, write_result
    from lashgen.settings import from_options

    settings = from_options(AppearanceSettings, args, views=args.views,
                            resolution=image_size(args.resolution, "--resolution") if args.resolution else None,
                            shadows=not args.no_shadows,
                            **({} if args.pheomelanin_ratio is None else
                               {"pheomelanin_ratio": parse_pheomelanin_ratio(args.pheomelanin_ratio)}))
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
    from lashgen.appearance.fit import AppearanceSettings
    from lashgen.settings import add_options

    # the settings' own options (their defaults are the settings docs/fit-appearance.md measured)
    add_options(sp, AppearanceSettings)
    sp.add_argument("--views", nargs="*", help="view names to use (default: all)")
    sp.add_argument("--resolution", help="WIDTHxHEIGHT to fit at (default: the photos' own)")
    sp.add_argument("--no-shadows", action="store_true",
                    help="do not darken inpainted backgrounds by the lashes' shadows (rendered on the eye mesh)")
    ratio = AppearanceSettings.__dataclass_fields__["pheomelanin_ratio"].default
    sp.add_argument("--pheomelanin-ratio",
                    help=f"hair model: pheomelanin held at this multiple of eumelanin (default {ratio}), or 'free'")
    sp.add_argument("--quiet", action="store_true")
    sp.set_defaults(func=cmd_fit_appearance)
