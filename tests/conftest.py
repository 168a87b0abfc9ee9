import os

# quiet, deterministic runs; render tests pick the LLVM backend
os.environ.setdefault("LASHGEN_QUIET", "1")
