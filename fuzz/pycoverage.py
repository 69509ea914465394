# SPDX-License-Identifier: GPL-3.0-or-later
"""What the Python fuzzers share: line coverage of the watched files (the signal that keeps an input in the
corpus) and the exception an input that runs past the time limit raises."""


class Tracer:
    """A sys.settrace hook that records the (file, line) pairs executed in `watched` files; `new` turns true
    when an input reached a line no earlier input did (the caller resets it)."""

    def __init__(self, watched):
        self.watched = watched
        self.lines = set()
        self.new = False

    def __call__(self, frame, event, arg):
        return self.local if frame.f_code.co_filename in self.watched else None

    def local(self, frame, event, arg):
        if event == "line":
            key = (frame.f_code.co_filename, frame.f_lineno)
            if key not in self.lines:
                self.lines.add(key)
                self.new = True
        return self.local


class Hang(Exception):
    """Raised from the SIGALRM handler when one input takes longer than the fuzzer's time limit."""
