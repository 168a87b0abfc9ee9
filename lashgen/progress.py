"""The one progress bar of every long command (synth, capture, reconstruct, fit-appearance,
train-segmenter), on stderr.

On a terminal it redraws one line, at most twice a second: label, bar, done/total, rate, ETA
and a note. Elsewhere (a log file, a batch job) it writes a plain line every ``plain_every``
seconds and at the end, so logs stay readable. ``quiet`` writes nothing.

    with Bar("synth", 100, unit="img", done=40) as bar:   # 40 already there (a resumed run)
        for i in range(40, 100):
            ...
            bar.update(i + 1)
"""

import sys
import time

WIDTH = 24  # characters of the bar itself
REDRAW_S = 0.5  # seconds between two redraws on a terminal
PLAIN_EVERY_S = 30.0  # seconds between two plain lines when not on a terminal


def clock(seconds):
    """hh:mm:ss of a duration, '--:--:--' when unknown."""
    if seconds is None or seconds != seconds or seconds == float("inf"):
        return "--:--:--"
    return time.strftime("%H:%M:%S", time.gmtime(max(0.0, seconds)))


def rate_text(per_second, unit):
    """'3.2 img/s', or per minute when slower than one a second."""
    if per_second <= 0:
        return f"-- {unit}/s"
    return f"{per_second:.1f} {unit}/s" if per_second >= 1 else f"{per_second * 60:.1f} {unit}/min"


class Bar:
    """label : what runs ('synth'); total : units to do; unit : their name ('img', 'step');
    done : units already done before this run (not counted in the rate); time_limit : seconds
    after which the command stops whatever is left (the ETA never goes past it)."""

    def __init__(self, label, total, *, unit="", done=0, quiet=False, stream=None, plain_every=PLAIN_EVERY_S,
                 tty=None, time_limit=None):
        self.label, self.total, self.unit = label, max(int(total), 0), unit
        self.done0 = self.done = int(done)
        self.quiet, self.stream = quiet, stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.plain_every = plain_every
        self.time_limit = time_limit
        self.t0 = time.monotonic()
        self.last = -1e9
        self.note = ""
        self.closed = False

    def __enter__(self):
        self.update(self.done, force=True)
        return self

    def __exit__(self, *exc):
        self.close()

    def elapsed(self):
        return time.monotonic() - self.t0

    def eta(self):
        """Seconds left at this run's rate, None before its first unit."""
        new = self.done - self.done0
        if new <= 0:
            return None if self.time_limit is None else self.time_limit - self.elapsed()
        left = (self.total - self.done) * self.elapsed() / new
        return left if self.time_limit is None else min(left, self.time_limit - self.elapsed())

    def line(self):
        fill = int(WIDTH * self.done / max(self.total, 1))
        rate = (self.done - self.done0) / max(self.elapsed(), 1e-9)
        text = (f"{self.label} [{'#' * fill}{'.' * (WIDTH - fill)}] {self.done}/{self.total} {self.unit}  "
                f"{rate_text(rate, self.unit or 'it')}  {clock(self.elapsed())} elapsed, ETA {clock(self.eta())}")
        return f"{text}  {self.note}".rstrip()

    def update(self, done, *, note=None, force=False):
        """Set the units done (and the note) and redraw when it is time."""
        self.done = int(done)
        if note is not None:
            self.note = note
        if self.quiet or self.closed:
            return
        now = time.monotonic()
        if not force and now - self.last < (REDRAW_S if self.tty else self.plain_every):
            return
        self.last = now
        if self.tty:
            self.stream.write("\r" + self.line()[:160].ljust(100))
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def step(self, n=1, *, note=None):
        self.update(self.done + n, note=note)

    def close(self, *, note=None):
        """The last line (once)."""
        if self.closed:
            return
        if not self.quiet:
            self.update(self.done, note=note, force=True)
            if self.tty:
                self.stream.write("\n")
                self.stream.flush()
        self.closed = True
