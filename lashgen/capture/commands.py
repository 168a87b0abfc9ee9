"""CLI command ``lashgen capture`` (a synthetic multi-view capture); ``register`` adds it."""

from lashgen.model.params import LASH_MODELS
from lashgen.validate import count_option, image_size, seed_option


def cmd_capture(args):
    from lashgen.capture.run import run_capture

    res = image_size(args.resolution, "--resolution") if args.resolution else None
    run_capture(args.out, seed=args.seed, resolution=res, spp=args.spp, lash_model=args.lash_model, rig=args.rig,
                eye=getattr(args, "eye", None), params=args.params, views=args.views, backgrounds=args.backgrounds,
                repeats=args.repeats, skin_hair=not args.no_skin_hair)
    return 0


def register(sub, eye_help):
    """Add ``capture`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("capture", help="render one individual from every camera of the 12-camera rig")
    sp.add_argument("--out", required=True)
    sp.add_argument("--seed", type=seed_option, default=0)
    sp.add_argument("--resolution", help="WIDTHxHEIGHT (default 2048x1536: in-focus lashes ~4 px wide)")
    sp.add_argument("--spp", type=count_option, default=16,
                    help="samples per pixel (default 16, the captures docs/fit-appearance.md measured)")
    sp.add_argument("--lash-model", choices=LASH_MODELS, default="hair")
    sp.add_argument("--rig", default="capture12")
    sp.add_argument("--eye", help=eye_help + " (default: a random morphology from the seed)")
    sp.add_argument("--params", help="parameter file (default: a random person from the seed)")
    sp.add_argument("--views", nargs="*", help="camera names to render (default: all)")
    sp.add_argument("--backgrounds", action="store_true",
                    help="also render what every view shows behind its lashes, their shadows kept "
                         "(truth/background_<view>.exr)")
    sp.add_argument("--repeats", action="store_true",
                    help="also render a second shot of every view with another seed (views/<view>.repeat.exr): "
                         "fit-appearance then measures the photos' own noise floor")
    sp.add_argument("--no-skin-hair", action="store_true",
                    help="no brow or vellus hair on the skin (default: drawn from the seed, in the photos only)")
    sp.set_defaults(func=cmd_capture)
