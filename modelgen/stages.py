"""The time of each derivation stage, on a stream (climb derive: stderr).

In a terminal the running stage is shown on one progress line, rewritten when it ends; in a
file or a pipe each stage is one line `model: stage 1.23 s` once it ends. Without a stream
nothing is written (the library default). A stage that fails prints no time, so that a bad spec
still gives one line on stderr: its error.
"""
from __future__ import annotations

import time
from contextlib import contextmanager


class StageClock:
    def __init__(self, model: str, stream=None):
        self.model = model
        self.stream = stream
        self.times: dict = {}
        tty = getattr(stream, "isatty", None)
        self.tty = bool(tty and tty())

    @contextmanager
    def __call__(self, stage: str):
        if self.stream is not None and self.tty:
            self.stream.write(f"\r\033[K{self.model}: {stage} ...")
            self.stream.flush()
        t0 = time.perf_counter()
        try:
            yield
        except BaseException:
            # a failed stage prints no time: its error is the one line that follows
            if self.stream is not None and self.tty:
                self.stream.write("\r\033[K")
                self.stream.flush()
            raise
        dt = time.perf_counter() - t0
        self.times[stage] = self.times.get(stage, 0.0) + dt
        if self.stream is not None:
            self.stream.write(("\r\033[K" if self.tty else "") + f"{self.model}: {stage} {dt:.2f} s\n")
            self.stream.flush()

