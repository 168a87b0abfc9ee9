"""The ``lashgen`` command line: a thin shell over each package's ``commands.py``, which
registers that package's sub-commands. Bad input ends with one line ``lashgen: error: ...``
naming the file, field and allowed range, and exit status 2."""

import argparse
import importlib
import sys
from pathlib import Path

from lashgen.errors import LashgenError

# the packages whose commands.py registers sub-commands, in the order --help lists them
COMMAND_PACKAGES = ("model", "eye", "synth", "capture", "reconstruct", "appearance", "estimate", "edit", "segment", "study")
EYE_HELP = ("eye region: a morphology JSON, an annotation JSON or a registered mesh (OBJ/PLY with "
            "<stem>.lashgen.json beside it); default: the built-in default eye")


class Parser(argparse.ArgumentParser):
    """argparse with lashgen's one-line errors: a bad option is one line naming it and the
    command whose --help lists what is allowed (no usage block)."""

    def error(self, message):
        print(f"lashgen: error: {self.prog}: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def build_parser():
    p = Parser(prog="lashgen", description="Semantic eyelash model, eye-region rendering, "
               "fitting and labelled synthetic eye images.")
    p.add_argument("--debug", action="store_true",
                   help="show the full traceback of an unexpected error (default: one line)")
    p.add_argument("--variant", choices=["auto", "llvm_ad_rgb", "cuda_ad_rgb"],
                   help="Mitsuba variant (default auto: CUDA where a GPU works, else LLVM on the CPU)")
    sub = p.add_subparsers(dest="command", required=True)
    for package in COMMAND_PACKAGES:
        importlib.import_module(f"lashgen.{package}.commands").register(sub, EYE_HELP)
    return p


def main(argv=None):
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # --help (0) or a bad option, already reported in one line (2)
        return e.code
    if getattr(args, "variant", None):  # read by lashgen.render.backend, here and in workers
        import os

        os.environ["LASHGEN_VARIANT"] = args.variant
    try:
        return args.func(args) or 0
    except LashgenError as e:
        print(f"lashgen: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lashgen: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug or an unforeseen input: one line unless --debug
        if args.debug:
            raise
        where = ""
        tb = e.__traceback__
        while tb is not None:
            where = f" at {Path(tb.tb_frame.f_code.co_filename).name}:{tb.tb_lineno}"
            tb = tb.tb_next
        text = " ".join(str(e).split())[:300]
        print(f"lashgen: error: unexpected {type(e).__name__}{where}: {text} (rerun with lashgen --debug "
              f"{args.command} ... for the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
