"""CLI command ``lashgen edit`` (the browser editor); ``register`` adds it.

    lashgen edit [--params FILE] [--eye EYE] [--seed N] [--port 8765] [--no-browser] [--no-preview]
"""

import sys

from lashgen.validate import image_size, integer_option, seed_option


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


def register(sub, eye_help):
    """Add ``edit`` to the argparse sub-parsers ``sub``."""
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
