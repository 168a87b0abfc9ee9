"""CLI command ``lashgen study closed-loop``; ``register`` adds it.

    lashgen study closed-loop --n N --out DIR [--seed S] [--resolution WxH] [--spp N] [--views N]
                              [--masks builtin|truth] [--backend local|ray] ...
"""

from pathlib import Path
import sys


def cmd_closed_loop(args):
    from lashgen.settings import from_options
    from lashgen.study.closed_loop import StudySettings, run_study
    from lashgen.study.compare import prior_counts
    from lashgen.validate import image_size

    fixed = {"resolution": image_size(args.resolution, "--resolution")} if args.resolution else {}
    for name in ("prior", "reconstruct_settings"):  # so that a rerun or a Ray task finds them from anywhere
        if getattr(args, name):
            fixed[name] = str(Path(getattr(args, name)).resolve())
    settings = from_options(StudySettings, args, **fixed)
    report = run_study(args.out, args.n, settings, backend=args.backend, address=args.address,
                       cpus_per_person=args.cpus_per_person, retry_failed=args.retry_failed, quiet=args.quiet)
    line = f"wrote {args.out}/report.md: {report['finished']} of {report['people']} people through every stage"
    if "prior" in report:
        recovered, missed, _ = prior_counts(report["prior"])
        line += f"; {recovered} of {recovered + missed} profiles recovered"
    print(line, file=sys.stderr)
    return 0


def register(sub, eye_help):  # eye_help: every package's register takes it; the study has no --eye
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
    add_options(cl, StudySettings)
    cl.add_argument("--resolution", help="WIDTHxHEIGHT of the captures (default 2048x1536)")
    cl.add_argument("--backend", choices=BACKENDS, default="local",
                    help="local: the people one after another here; ray: on a Ray cluster (the [ray] extra; the "
                         "study folder must be on a filesystem every node mounts)")
    cl.add_argument("--address", help="Ray cluster address (default: a private local Ray)")
    cl.add_argument("--cpus-per-person", type=number_option(0.0), default=1.0,
                    help="Ray CPUs (and render threads) per person's task (default 1)")
    cl.add_argument("--retry-failed", action="store_true",
                    help="run again the stages that stopped a person with an error")
    cl.add_argument("--quiet", action="store_true")
    cl.set_defaults(func=cmd_closed_loop)
