"""CLI commands ``lashgen edit`` and ``lashgen export``; ``register`` adds them.

    lashgen edit [--params FILE] [--eye EYE] [--seed N] [--port 8765] [--no-browser] [--no-preview]
    lashgen export (--params FILE | --strands FILE) [--eye EYE] [--seed N] --out lashes.usd
"""

import sys
from pathlib import Path

from lashgen.errors import LashgenError
from lashgen.validate import image_size, integer_option, seed_option

OUT_SUFFIXES = (".json", ".ply", ".obj", ".usd", ".usda", ".usdc")


def _size(text):
    return image_size(text, "--preview-size", example="320x240")


def cmd_edit(args):
    from lashgen.edit.server import serve
    from lashgen.edit.session import EditSession
    from lashgen.model import load_params

    params = load_params(args.params) if args.params else None
    session = EditSession(params, args.eye, seed=args.seed)
    preview = None
    if not args.no_preview:
        from lashgen.edit.preview import PreviewRenderer

        preview = PreviewRenderer(size=_size(args.preview_size), rig=args.rig, variant=getattr(args, "variant", None))
    server = serve(session, host=args.host, port=args.port, preview=preview, quiet=not args.verbose)
    print(f"lashgen edit: serving {server.url} (Ctrl-C stops)", file=sys.stderr, flush=True)
    import signal

    def stop(signum, frame):  # a terminated editor stops its preview worker too
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    if not args.no_browser:
        import webbrowser

        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def cmd_export(args):
    from lashgen.eye import load_eye
    from lashgen.model import Strands, load_params, read_strands, sample_lashes, write_strands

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
        from lashgen.model import default_params

        params = default_params() if args.params == "default" else load_params(args.params)
        strands = Strands.from_lashset(sample_lashes(params, eye, args.seed), samples=args.samples)
    meshes = None if eye is None or args.no_eye else eye.meshes
    write_strands(strands, out, meshes=meshes)
    n_up = len(strands.by_lid("upper"))
    extra = f" and the eye region ({len(meshes)} meshes)" if meshes and out.suffix.lower().startswith(".usd") else ""
    print(f"wrote {out}: {len(strands)} lashes ({n_up} upper, {len(strands) - n_up} lower){extra}", file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``edit`` and ``export`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("edit", help="edit the lash model in the browser (local web application)")
    sp.add_argument("--params", help="parameter file to start from (default: the built-in default person)")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--seed", type=seed_option, default=0, help="sampling seed to start from (default 0)")
    sp.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    sp.add_argument("--port", type=integer_option(0, 65535), default=8765,
                    help="port (default 8765; 0 picks a free one)")
    sp.add_argument("--no-browser", action="store_true", help="do not open a browser window")
    sp.add_argument("--no-preview", action="store_true", help="no Mitsuba preview render (3D view only)")
    sp.add_argument("--preview-size", default="320x240", help="preview image WIDTHxHEIGHT (default 320x240)")
    sp.add_argument("--rig", default="studio", help="rig of the preview's camera and lights (default studio)")
    sp.add_argument("--verbose", action="store_true", help="log every request")
    sp.set_defaults(func=cmd_edit)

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
