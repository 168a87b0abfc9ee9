"""The ``lashgen`` command line. Bad input ends with one line ``lashgen: error: ...``
naming the file, field and allowed range, and exit status 2."""

import argparse
import sys
from pathlib import Path

from lashgen.errors import LashgenError
from lashgen.fileio import pretty_json


def _eye(args):
    from lashgen.eye import load_eye

    return load_eye(getattr(args, "eye", None))


def _params(path):
    from lashgen.model import default_params, load_params

    return default_params() if path is None else load_params(path)


def cmd_params(args):
    from lashgen.model import default_params, default_prior, load_params

    if args.action == "default":
        params = default_params()
    elif args.action == "random":
        params = default_prior().random_person(args.seed)
    else:  # check
        if not args.file:
            raise LashgenError("params check: give the parameter file to check")
        params = load_params(args.file)
        print(f"{args.file}: ok ({params.upper.count:.0f} upper, {params.lower.count:.0f} lower lashes expected)",
              file=sys.stderr)
        return 0
    text = pretty_json(params.to_dict())
    if args.out:
        from lashgen.fileio import atomic_write_text
        atomic_write_text(args.out, text)
    else:
        sys.stdout.write(text)
    return 0


def cmd_sample(args):
    from lashgen.model import Strands, sample_lashes, write_strands

    params = _params(args.params)
    eye = _eye(args)
    lashes = sample_lashes(params, eye, args.seed)
    strands = Strands.from_lashset(lashes, samples=args.samples, appearance=not args.no_appearance)
    write_strands(strands, args.out)
    n_up = int(lashes.lid_mask("upper").sum())
    print(f"wrote {args.out}: {len(lashes)} lashes ({n_up} upper, {len(lashes) - n_up} lower)", file=sys.stderr)
    return 0


def cmd_eye(args):
    from lashgen.eye.loading import export_registered, write_eye_mesh

    eye = _eye(args)
    out = Path(args.out)
    if args.registered:
        ann = export_registered(eye, out)
        print(f"wrote {out} and {ann}", file=sys.stderr)
    else:
        write_eye_mesh(eye, out)
        print(f"wrote {out} ({', '.join(eye.meshes)})", file=sys.stderr)
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="lashgen", description="Semantic eyelash model, eye-region rendering, "
                                "fitting and labelled synthetic eye images.")
    sub = p.add_subparsers(dest="command", required=True)
    eye_help = ("eye region: a morphology JSON, an annotation JSON or a registered mesh (OBJ/PLY with "
                "<stem>.lashgen.json beside it); default: the built-in default eye")

    sp = sub.add_parser("params", help="print, draw or check a parameter file")
    sp.add_argument("action", choices=["default", "random", "check"],
                    help="default: the average person; random: a random person (--seed); check FILE")
    sp.add_argument("file", nargs="?", help="parameter file (for check)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the random person")
    sp.add_argument("--out", help="write to this file instead of standard output")
    sp.set_defaults(func=cmd_params)

    sp = sub.add_parser("sample", help="sample lash geometry from a parameter file")
    sp.add_argument("--params", help="parameter file (default: the built-in default person)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--out", required=True, help="output .json (strands file), .ply or .obj (polylines with radii)")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--samples", type=int, default=16, help="points per lash (>= 2, default 16)")
    sp.add_argument("--no-appearance", action="store_true", help="geometry only (no radius, albedo, melanin)")
    sp.set_defaults(func=cmd_sample)

    sp = sub.add_parser("eye", help="write an eye region's meshes")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--out", required=True, help="output .obj")
    sp.add_argument("--registered", action="store_true",
                    help="write the skin with its implantation annotation (<stem>.lashgen.json), "
                         "loadable again with --eye")
    sp.set_defaults(func=cmd_eye)

    from lashgen.fit import commands as fit_commands

    fit_commands.register(sub, eye_help)
    return p



def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "samples", 2) < 2:
        parser.error("--samples must be >= 2")
    try:
        return args.func(args) or 0
    except LashgenError as e:
        print(f"lashgen: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lashgen: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
