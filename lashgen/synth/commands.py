"""CLI commands ``lashgen synth``, ``verify`` and ``render``; ``register`` adds them.

    lashgen synth --n N --out DIR [--seed S] [--config FILE ...] [--backend local|ray] ...
    lashgen verify DIR [--quick]
    lashgen render [--params FILE] [--eye EYE] [--rig studio] --out DIR
"""

import sys

from lashgen.errors import LashgenError
from lashgen.fileio import pretty_json
from lashgen.model.params import LASH_MODELS
from lashgen.validate import count_option, seed_option


def _synth_config(args):
    from lashgen.synth.config import defaults, load_config, validate

    configs = getattr(args, "config", None) or []
    cfg = load_config(configs) if configs else defaults()
    img = cfg["image"]
    for key in ("width", "height", "spp", "lash_spp", "eye_spp"):
        if getattr(args, key, None) is not None:
            img[key] = getattr(args, key)
    if getattr(args, "exr", False):
        img["exr"] = True
    if getattr(args, "lash_model", None):
        cfg["look"]["lash_model"] = args.lash_model
    if getattr(args, "no_photo", False):
        cfg["photo"].update({k: 0.0 for k in cfg["photo"] if k.startswith("p_")})
    return validate(cfg, source="options")


def cmd_synth(args):
    from lashgen.synth.runner import run_synth

    if args.print_config:
        from lashgen.synth.config import defaults

        sys.stdout.write(pretty_json({"version": 1, **defaults()}))
        return 0
    if args.n is None or args.out is None:
        raise LashgenError("synth: --n and --out are required")
    if args.n < 1:
        raise LashgenError(f"--n: {args.n} must be >= 1")
    cfg = _synth_config(args)
    done, failed = run_synth(cfg, n=args.n, out_dir=args.out, seed=args.seed, workers=args.workers,
                             quiet=args.quiet, backend=args.backend, address=args.address,
                             cpus_per_worker=args.cpus_per_worker, gpus_per_worker=args.gpus_per_worker)
    print(f"{args.out}: {done} of {args.n} samples finished" + (f", {failed} failed (rerun to retry)" if failed
                                                               else ""), file=sys.stderr)
    return 0 if done == args.n else 1


def cmd_verify(args):
    from lashgen.synth.verify import verify_dataset

    problems = verify_dataset(args.dir, checksums=not args.quick)
    for p in problems:
        print(p)
    from lashgen.synth.manifest import read_rows

    rows, _ = read_rows(args.dir)
    print(f"{args.dir}: {len(rows)} samples, " + ("OK" if not problems else f"{len(problems)} problems"),
          file=sys.stderr)
    return 0 if not problems else 1


def cmd_render(args):
    from lashgen.eye import load_eye
    from lashgen.model.commands import params_or_default
    from lashgen.synth.sample import draw_spec, render_spec

    cfg = _synth_config(args)
    cfg["camera"].update(yaw=[0.0, 0.0], pitch=[0.0, 0.0], roll=[0.0, 0.0], target_jitter=[0.0, 0.0],
                         focus_offset=[0.0, 0.0])
    cfg["lighting"].update(rig=args.rig, yaw=[0.0, 0.0], pitch=[0.0, 0.0], intensity=[1.0, 1.0], kinds={"rig": 1.0})
    cfg["exposure"].update(ev=[0.0, 0.0])
    spec = draw_spec(cfg, args.seed, 0)
    from lashgen.render.rigs import load_rig

    rig = load_rig(args.rig)
    cam = rig.cameras_at(cfg["image"]["width"], cfg["image"]["height"])[0]
    spec.camera = cam.to_dict()
    spec.params = params_or_default(args.params).to_dict()
    spec.lash_seed = args.seed
    eye = load_eye(args.eye)
    if eye.morphology is not None:
        spec.morphology = eye.morphology.to_dict()
    row = render_spec(spec, cfg, args.out, eye=eye, flat=True)
    print(f"wrote {args.out}: {', '.join(v for k, v in row.items() if k not in ('index', 'seed', 'files', 'lashes'))}",
          file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``synth``, ``verify`` and ``render`` to the argparse sub-parsers ``sub``."""
    sp = sub.add_parser("synth", help="render a labelled synthetic dataset")
    sp.add_argument("--n", type=count_option, help="number of samples")
    sp.add_argument("--out", help="dataset folder (created; rerunning resumes)")
    sp.add_argument("--seed", type=seed_option, default=0, help="run seed: sample i depends only on (seed, i)")
    sp.add_argument("--width", type=count_option, help="image width (default 640)")
    sp.add_argument("--height", type=count_option, help="image height (default 480)")
    sp.add_argument("--spp", type=count_option, help="samples per pixel (default 16, multijitter "
                    "sampler: docs/performance.md)")
    sp.add_argument("--lash-spp", type=int, help="more samples in each lash pixel (default 25, a square "
                    "number; 0: none)")
    sp.add_argument("--eye-spp", type=int, help="more samples in each pixel seen through the cornea or the "
                    "tear film (default 25, a square number; 0: none)")
    sp.add_argument("--workers", type=count_option, help="render workers (local default: one per core, as memory "
                    "allows at 1.5 GiB each, each with cores / workers threads; ray default: as many as the "
                    "cluster's CPUs / --cpus-per-worker allow)")
    sp.add_argument("--backend", choices=["local", "ray"], default="local",
                    help="local processes, or Ray actors on a Ray cluster (pip install 'lashgen[ray]')")
    sp.add_argument("--address", help="ray: cluster address (default: RAY_ADDRESS or a new local Ray; "
                    "'auto': the cluster started on this machine by 'ray start')")
    sp.add_argument("--cpus-per-worker", type=float, help="ray: CPUs each worker reserves and renders with (default 1)")
    sp.add_argument("--gpus-per-worker", type=float, default=0.0, help="ray: GPUs each worker reserves (default 0)")
    sp.add_argument("--config", action="append", help="JSON config with the randomisation ranges (see "
                    "--print-config); repeat to combine several, later files overriding earlier ones key by key")
    sp.add_argument("--lash-model", choices=LASH_MODELS, help="lash appearance model (default hair)")
    sp.add_argument("--exr", action="store_true", help="also write the linear RGB as EXR")
    sp.add_argument("--no-photo", action="store_true",
                    help="images as rendered: none of the photo section's lens and processing steps (defocus, "
                         "aberration, vignetting, demosaicing, white balance, tone, sharpening, resizing, JPEG)")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument("--print-config", action="store_true", help="print the default config and exit")
    sp.set_defaults(func=cmd_synth)

    sp = sub.add_parser("verify", help="check a dataset: files present, checksums, no partial or orphaned files")
    sp.add_argument("dir")
    sp.add_argument("--quick", action="store_true", help="sizes only, no sha256")
    sp.set_defaults(func=cmd_verify)

    sp = sub.add_parser("render", help="render one image with all its labels from a parameter file")
    sp.add_argument("--params", help="parameter file (default: the built-in default person)")
    sp.add_argument("--out", required=True, help="output folder")
    sp.add_argument("--eye", help=eye_help)
    sp.add_argument("--seed", type=seed_option, default=0)
    sp.add_argument("--rig", default="studio", help="lighting / camera rig (built-in name or JSON path)")
    sp.add_argument("--width", type=count_option)
    sp.add_argument("--height", type=count_option)
    sp.add_argument("--spp", type=count_option)
    sp.add_argument("--lash-model", choices=LASH_MODELS)
    sp.add_argument("--exr", action="store_true")
    sp.set_defaults(func=cmd_render, config=None)
