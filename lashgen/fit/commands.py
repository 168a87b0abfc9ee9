"""CLI commands of the model-fitting tools (fit-model, calibrate, stats, transfer,
resample). ``register`` adds them to the ``lashgen`` parser."""


def register(sub, eye_help):
    """Add this module's sub-commands to the argparse sub-parsers ``sub``."""
    return sub
