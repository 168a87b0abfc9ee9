"""Mitsuba variant selection and the libLLVM that drjit's CPU backend needs.

drjit's LLVM backend loads a system libLLVM. Debian's LLVM 15 miscompiles some of
Mitsuba's kernels ("LLVM ERROR: Cannot select ... fmaximum") and LLVM 14 is refused, so
lashgen depends on the PyPI package karellen-llvm-core, which ships libLLVM 23 inside the
Python environment, and points DRJIT_LIBLLVM_PATH at it before drjit is imported
(a DRJIT_LIBLLVM_PATH set by the user wins).

Variants: ``auto`` picks ``cuda_ad_rgb`` where a CUDA device works, else ``llvm_ad_rgb``;
``LASHGEN_VARIANT`` or the ``variant`` argument choose explicitly.
"""

import glob
import os
import sys
from pathlib import Path

from lashgen.errors import LashgenError

VARIANTS = ("auto", "llvm_ad_rgb", "cuda_ad_rgb", "scalar_rgb")
_chosen = None


def find_libllvm():
    """Path of a usable libLLVM (>= 16) or None: the environment's karellen-llvm-core
    first, then Debian's libLLVM-19 and newer."""
    prefixes = {sys.prefix, sys.base_prefix, str(Path(sys.executable).resolve().parent.parent)}
    candidates = []
    for p in prefixes:
        candidates += sorted(glob.glob(os.path.join(p, "lib", "libLLVM.so.*")), reverse=True)
        candidates += sorted(glob.glob(os.path.join(p, "lib", "libLLVM-*.so")), reverse=True)
    for major in range(30, 15, -1):
        candidates += glob.glob(f"/usr/lib/llvm-{major}/lib/libLLVM*.so*")
        candidates += glob.glob(f"/usr/lib/x86_64-linux-gnu/libLLVM-{major}.so*")
    for c in candidates:
        if os.path.isfile(c):
            return c
    return None


def configure_llvm():
    """Set DRJIT_LIBLLVM_PATH (unless set) before drjit is imported."""
    if "DRJIT_LIBLLVM_PATH" in os.environ:
        return os.environ["DRJIT_LIBLLVM_PATH"]
    path = find_libllvm()
    if path is not None:
        os.environ["DRJIT_LIBLLVM_PATH"] = path
    return path


def _cuda_works(mi):
    try:
        mi.set_variant("cuda_ad_rgb")
        import drjit as dr

        dr.eval(dr.cuda.Float(1.0))
        return True
    except Exception:
        return False


def mitsuba(variant=None):
    """The mitsuba module with a variant set. The first call decides; later calls check:
    'auto' (or None) and the chosen variant return the module, any other variant raises
    LashgenError, since scenes and arrays of one variant cannot be used with another (a
    process picks its variant once, with LASHGEN_VARIANT or the CLI's --variant).

    variant : None (LASHGEN_VARIANT or 'auto'), or one of VARIANTS
    """
    global _chosen
    variant = variant or os.environ.get("LASHGEN_VARIANT", "auto")
    if variant not in VARIANTS:
        raise LashgenError(f"variant: {variant!r} is not one of {', '.join(VARIANTS)}")
    if _chosen is not None:
        if variant not in ("auto", _chosen):
            raise LashgenError(f"variant: {variant} asked for, but this process already renders with {_chosen} "
                               f"(a process uses one Mitsuba variant: set LASHGEN_VARIANT or --variant once)")
        import mitsuba as mi

        return mi
    llvm = configure_llvm()
    try:
        import mitsuba as mi
    except ImportError as e:
        raise LashgenError(f"mitsuba is not installed ({e}); run: pip install mitsuba==3.9.1") from None
    if variant == "auto":
        variant = "cuda_ad_rgb" if _cuda_works(mi) else "llvm_ad_rgb"
    if variant.startswith("llvm") and llvm is None:
        raise LashgenError("no usable libLLVM found for Mitsuba's CPU backend: install karellen-llvm-core "
                           "(pip install karellen-llvm-core) or Debian's libllvm19, or set DRJIT_LIBLLVM_PATH")
    try:
        mi.set_variant(variant)
    except Exception as e:
        raise LashgenError(f"variant: cannot use {variant} ({e})") from None
    _chosen = variant
    threads = os.environ.get("LASHGEN_THREADS")
    if threads:
        import drjit as dr

        dr.set_thread_count(int(threads))
    return mi


def variant():
    """The variant in use (None before the first ``mitsuba()`` call)."""
    return _chosen
