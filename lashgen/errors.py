"""One error type for bad input: its message is the single line the user sees."""


class LashgenError(ValueError):
    """Bad input (file, field, value). ``str(err)`` names the file, the field and the
    allowed range; the CLI prints it as one line, without a traceback. Line breaks and
    other control characters that a quoted field name or value brings in are escaped, so
    the message stays one line whatever the input held."""

    def __init__(self, message):
        text = str(message)
        if any(ch < " " for ch in text):
            text = "".join(ch if ch >= " " else repr(ch)[1:-1] for ch in text)
        super().__init__(text)


def where(source, field):
    """``'file: field'`` prefix for error messages; either part may be empty."""
    parts = [str(p) for p in (source, field) if p not in (None, "")]
    return ": ".join(parts)
