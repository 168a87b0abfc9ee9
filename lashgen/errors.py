"""One error type for bad input: its message is the single line the user sees."""


class LashgenError(ValueError):
    """Bad input (file, field, value). ``str(err)`` names the file, the field and the
    allowed range; the CLI prints it as one line, without a traceback."""


def where(source, field):
    """``'file: field'`` prefix for error messages; either part may be empty."""
    parts = [str(p) for p in (source, field) if p not in (None, "")]
    return ": ".join(parts)
