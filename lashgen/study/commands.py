"""CLI command ``lashgen study closed-loop``; ``register`` adds it.

    lashgen study closed-loop --n N --out DIR [--seed S] [--resolution WxH] [--spp N] [--views N]
                              [--masks builtin|truth] [--backend local|ray] ...
"""

import sys


def cmd_closed_loop(args):
    from lashgen.settings import from_options
    from lashgen.study.closed_loop import StudySettings, run_study
    from lashgen.validate import image_size

    fixed = {"resolution": image_size(args.resolution, "--resolution")} if args.resolution else {}
    settings = from_options(StudySettings, args, **fixed)
    report = run_study(args.out, args.n, settings, backend=args.backend, address=args.address,
                       cpus_per_person=args.cpus_per_person, quiet=args.quiet)
    line = f"wrote {args.out}/report.md: {report['finished']} of {report['people']} people through every stage"
    if "prior" in report:
        total = sum(len(lid) for lid in report["prior"].values())
        inside = sum(e["inside"] for lid in report["prior"].values() for e in lid.values())
        line += f"; {inside} of {total} profiles with the generating mean inside the recovered 95 % interval"
    print(line, file=sys.stderr)
    return 0


def register(sub, eye_help):
    """Add ``study`` (with its sub-command ``closed-loop``) to the argparse sub-parsers ``sub``."""
    from lashgen.settings import add_options
    from lashgen.study.closed_loop import BACKENDS, StudySettings
    from lashgen.validate import integer_option, number_option

    sp = sub.add_parser("study", help="studies over many people (closed-loop: from a prior back to a prior)")
    kinds = sp.add_subparsers(dest="study", required=True)
    cl = kinds.add_parser("closed-loop", help="people from a prior captured, reconstructed, fitted and "
                                              "calibrated, against the prior that drew them")
    cl.add_argument("--n", type=integer_option(1), required=True, help="people in the study (>= 1)")
    cl.add_argument("--out", required=True, help="study folder (a rerun resumes it)")
    add_options(cl, StudySettings, names=[n for n in StudySettings.__dataclass_fields__ if n != "resolution"])
    cl.add_argument("--resolution", help="WIDTHxHEIGHT of the captures (default 2048x1536)")
    cl.add_argument("--backend", choices=BACKENDS, default="local",
                    help="local: the people one after another here; ray: on a Ray cluster (the [ray] extra; the "
                         "study folder must be on a filesystem every node mounts)")
    cl.add_argument("--address", help="Ray cluster address (default: a private local Ray)")
    cl.add_argument("--cpus-per-person", type=number_option(0.0), help="Ray CPUs per person's stage (default 1)")
    cl.add_argument("--quiet", action="store_true")
    cl.set_defaults(func=cmd_closed_loop)
