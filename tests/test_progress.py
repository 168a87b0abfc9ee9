"""The one progress bar: rate and ETA from this run's units, a redrawn line on a terminal,
plain lines elsewhere, nothing when quiet."""

import io

from lashgen import progress
from lashgen.progress import Bar, clock, rate_text


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_rate_and_eta_count_only_this_runs_units(monkeypatch):
    now = Clock()
    monkeypatch.setattr(progress.time, "monotonic", now)
    bar = Bar("synth", 100, unit="img", done=40, stream=io.StringIO(), tty=False)
    assert bar.eta() is None
    now.t += 60.0
    bar.update(50)  # 10 images in a minute: 50 left take 5 minutes
    assert bar.eta() == 300.0
    assert "10.0 img/min" in bar.line() and "ETA 00:05:00" in bar.line() and "50/100 img" in bar.line()


def test_a_time_limit_caps_the_eta(monkeypatch):
    now = Clock()
    monkeypatch.setattr(progress.time, "monotonic", now)
    bar = Bar("train-segmenter", 10_000, unit="step", stream=io.StringIO(), tty=False, time_limit=600.0)
    now.t += 60.0
    bar.update(10)
    assert bar.eta() == 540.0


def test_a_terminal_gets_one_redrawn_line_and_a_log_plain_lines(monkeypatch):
    now = Clock()
    monkeypatch.setattr(progress.time, "monotonic", now)
    term, log = io.StringIO(), io.StringIO()
    bars = [Bar("capture", 12, unit="view", stream=term, tty=True), Bar("capture", 12, unit="view", stream=log,
                                                                         tty=False, plain_every=30.0)]
    for i in range(12):
        now.t += 10.0
        for bar in bars:
            bar.update(i + 1, note=f"view {i}")
    for bar in bars:
        bar.close()
        bar.close()  # once only
    assert term.getvalue().count("\r") == 13 and term.getvalue().endswith("\n") and term.getvalue().count("\n") == 1
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and 4 <= len(lines) <= 6  # every 30 s of 120 s, and the last
    assert lines[-1].startswith("capture [") and "12/12 view" in lines[-1] and lines[-1].endswith("view 11")


def test_quiet_writes_nothing():
    out = io.StringIO()
    with Bar("fit-appearance", 5, unit="it", stream=out, quiet=True, tty=True) as bar:
        for i in range(5):
            bar.step()
    assert out.getvalue() == "" and bar.done == 5


def test_clock_and_rate_text():
    assert clock(3725) == "01:02:05" and clock(None) == "--:--:--" and clock(float("inf")) == "--:--:--"
    assert rate_text(2.5, "img") == "2.5 img/s" and rate_text(0.1, "img") == "6.0 img/min"
    assert rate_text(0, "it") == "-- it/s"
