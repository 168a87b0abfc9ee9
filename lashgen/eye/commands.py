"""CLI command ``lashgen eye`` (an eye region's meshes); ``register`` adds it."""

import sys
from pathlib import Path


def cmd_eye(args):
    from lashgen.eye.loading import export_registered, load_eye, write_eye_mesh

    eye = load_eye(args.eye)
    out = Path(args.out)
    if args.registered:
        ann = export_registered(eye, out)
        print(f"wrote {out} and {ann}", file=sys.stderr)
    else:
        write_eye_mesh(eye, out)
        print(f"wrote {out} ({', '.join(eye.meshes)})", file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``eye`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("eye", help="write an eye region's meshes")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--out", required=True, help="output .obj")
    sp.add_argument("--registered", action="store_true",
                    help="write the skin with its implantation annotation (<stem>.lashgen.json), "
                         "loadable again with --eye")
    sp.set_defaults(func=cmd_eye)
