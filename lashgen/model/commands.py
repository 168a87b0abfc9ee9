"""CLI commands of the model: ``lashgen params``, ``sample`` and ``export``; ``register``
adds them.

    lashgen params default|random [--seed N]|check FILE [--out FILE]
    lashgen sample [--params FILE] [--eye EYE] [--seed N] --out lashes.json
    lashgen export (--params FILE | --strands FILE) [--eye EYE] [--seed N] --out lashes.usd
"""

import sys
from pathlib import Path

from lashgen.errors import LashgenError
from lashgen.fileio import pretty_json
from lashgen.validate import integer_option, seed_option

OUT_SUFFIXES = (".json", ".ply", ".obj", ".usd", ".usda", ".usdc")


def params_or_default(path):
    """The parameter file at ``path``, or the built-in default person when None."""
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

    from lashgen.eye import load_eye

    params = params_or_default(args.params)
    eye = load_eye(args.eye)
    lashes = sample_lashes(params, eye, args.seed)
    strands = Strands.from_lashset(lashes, samples=args.samples, appearance=not args.no_appearance)
    write_strands(strands, args.out)
    n_up = int(lashes.lid_mask("upper").sum())
    print(f"wrote {args.out}: {len(lashes)} lashes ({n_up} upper, {len(lashes) - n_up} lower)", file=sys.stderr)
    return 0


def cmd_export(args):
    from lashgen.eye import load_eye
    from lashgen.model import Strands, read_strands, sample_lashes, write_strands

    out = Path(args.out)
    if out.suffix.lower() not in OUT_SUFFIXES:
        raise LashgenError(f"--out: {out}: use one of {', '.join(OUT_SUFFIXES)}")
    if (args.params is None) == (args.strands is None):
        raise LashgenError("export: give exactly one of --params (sample lashes) or --strands (convert a file)")
    if args.strands:
        strands = read_strands(args.strands)
        eye = load_eye(args.eye) if args.eye else None
    else:
        eye = load_eye(args.eye)
        params = params_or_default(None if args.params == "default" else args.params)
        strands = Strands.from_lashset(sample_lashes(params, eye, args.seed), samples=args.samples)
    meshes = None if eye is None or args.no_eye else eye.meshes
    write_strands(strands, out, meshes=meshes)
    n_up = len(strands.by_lid("upper"))
    extra = f" and the eye region ({len(meshes)} meshes)" if meshes and out.suffix.lower().startswith(".usd") else ""
    print(f"wrote {out}: {len(strands)} lashes ({n_up} upper, {len(strands) - n_up} lower){extra}", file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``params``, ``sample`` and ``export`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("params", help="print, draw or check a parameter file")
    sp.add_argument("action", choices=["default", "random", "check"],
                    help="default: the average person; random: a random person (--seed); check FILE")
    sp.add_argument("file", nargs="?", help="parameter file (for check)")
    sp.add_argument("--seed", type=seed_option, default=0, help="seed of the random person")
    sp.add_argument("--out", help="write to this file instead of standard output")
    sp.set_defaults(func=cmd_params)

    sp = sub.add_parser("sample", help="sample lash geometry from a parameter file")
    sp.add_argument("--params", help="parameter file (default: the built-in default person)")
    sp.add_argument("--seed", type=seed_option, default=0)
    sp.add_argument("--out", required=True, help="output .json (strands file), .ply or .obj (polylines with radii)")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--samples", type=integer_option(2), default=16, help="points per lash (>= 2, default 16)")
    sp.add_argument("--no-appearance", action="store_true", help="geometry only (no radius, albedo, melanin)")
    sp.set_defaults(func=cmd_sample)

    sp = sub.add_parser("export", help="write lash strands (and the eye region) as USD, JSON, PLY or OBJ")
    sp.add_argument("--params", help="parameter file to sample lashes from ('default': the default person)")
    sp.add_argument("--strands", help="strands file to convert (.json, .ply, .obj, .usd*)")
    sp.add_argument("--eye", help=eye_help + " (with --strands: the eye to write beside them, none if not given)")
    sp.add_argument("--seed", type=seed_option, default=0, help="sampling seed (with --params)")
    sp.add_argument("--samples", type=integer_option(2), default=16,
                    help="points per lash (with --params, >= 2, default 16)")
    sp.add_argument("--no-eye", action="store_true", help="lashes only, no eye-region meshes in the USD file")
    sp.add_argument("--out", required=True, help="output .usd/.usdc (binary), .usda (text), .json, .ply or .obj")
    sp.set_defaults(func=cmd_export)
