"""CLI commands of the reconstruction. ``register`` adds them to the ``lashgen`` parser.

    lashgen reconstruct CAPTURE_DIR --out strands.json [--masks builtin|truth|DIR] [--views cam00 ...]
                        [--settings FILE] [--eye E] [--debug DIR]
    lashgen score-strands RECON TRUTH [--out scores.json]
"""

import json
import sys

from lashgen.errors import LashgenError


def cmd_reconstruct(args):
    from lashgen.reconstruct.pipeline import reconstruct
    from lashgen.reconstruct.settings import ReconstructSettings

    settings = ReconstructSettings.load(args.settings)
    reconstruct(args.capture, args.out, masks=args.masks, views=args.views, settings=settings, eye=args.eye,
                debug_dir=args.debug, quiet=args.quiet)
    return 0


def cmd_score_strands(args):
    from lashgen.fileio import atomic_write_text
    from lashgen.model import read_strands
    from lashgen.reconstruct.score import score_strands, summary_line

    recon, truth = read_strands(args.recon), read_strands(args.truth)
    if len(truth) == 0:
        raise LashgenError(f"{args.truth}: holds no lashes to score against")
    scores = score_strands(recon, truth, spacing=args.spacing)
    text = json.dumps(scores, indent=1) + "\n"
    if args.out:
        atomic_write_text(args.out, text)
    else:
        sys.stdout.write(text)
    print(f"score-strands: {summary_line(scores)}", file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add this module's sub-commands to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("reconstruct", help="reconstruct 3D lash strands from a multi-view capture's photos")
    sp.add_argument("capture", help="capture folder (capture.json, views, registered eye)")
    sp.add_argument("--out", required=True, help="strands file to write (.json, .ply or .obj); the report goes "
                                                 "to <stem>.report.json beside it")
    sp.add_argument("--masks", default="builtin",
                    help="lash probability maps: builtin (learned segmenter where shipped, else a Gabor hair "
                         "map), truth (the capture's truth mattes) or a folder of <view>.png maps")
    sp.add_argument("--views", nargs="+", help="views to use (default: all; at least two)")
    sp.add_argument("--settings", help="reconstruction settings JSON (any subset of the fields; see docs)")
    sp.add_argument("--eye", help=eye_help + " (default: the capture's registered eye)")
    sp.add_argument("--debug", help="folder for the debug pictures (2D lashes, point cloud, 3D lashes)")
    sp.add_argument("--quiet", action="store_true")
    sp.set_defaults(func=cmd_reconstruct)

    sp = sub.add_parser("score-strands", help="precision / recall / F1, strand consistency and lash recovery of "
                                              "reconstructed strands against true ones")
    sp.add_argument("recon", help="reconstructed strands file")
    sp.add_argument("truth", help="true strands file (a capture's strands.json or truth.json)")
    sp.add_argument("--spacing", type=float, default=0.05, help="resampling spacing, mm (default 0.05)")
    sp.add_argument("--out", help="scores JSON to write (default: stdout)")
    sp.set_defaults(func=cmd_score_strands)
