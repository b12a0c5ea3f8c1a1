"""Progress of long work on stderr (docs/usage.md): a bar on a terminal, redrawn in place; elsewhere
(CI, a pipe, a log file) a short line at most every LINE_INTERVAL_S seconds and one at the end;
nothing with --quiet. A command function reports through the callback `progress(done, total)`."""

from __future__ import annotations

import sys
import time

LINE_INTERVAL_S = 5.0   # elsewhere than a terminal: at most a line this often
BAR_WIDTH = 28


class Progress:
    """progress(done, total) of one piece of work, `unit` naming what is counted."""

    def __init__(self, label: str, quiet: bool, unit: str = "samples", *, stream=None, clock=time.monotonic,
                 interval_s: float = LINE_INTERVAL_S):
        self.label, self.unit, self.clock, self.interval_s = label, unit, clock, interval_s
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last_pct = -1
        self.t0 = None            # the first report (not a terminal)
        self.last_line = None     # when the last line was written (not a terminal)
        self.ended = False

    def __call__(self, done: int, total: int) -> None:
        if self.quiet or self.ended:
            return
        total = max(int(total), 1)
        done = min(max(int(done), 0), total)
        pct = int(100 * done / total)
        if self.tty:
            if pct != self.last_pct:
                fill = int(BAR_WIDTH * done / total)
                self.stream.write(f"\r{self.label}: [{'#' * fill}{'.' * (BAR_WIDTH - fill)}] {pct:3d}% "
                                  f"({done}/{total} {self.unit})")
                if done >= total:
                    self.stream.write("\n")
                    self.ended = True
                self.stream.flush()
        else:
            now = self.clock()
            if self.t0 is None:
                self.t0 = now
            since = self.last_line if self.last_line is not None else self.t0
            if done >= total or now - since >= self.interval_s:
                self.stream.write(f"{self.label}: {pct}% ({done}/{total} {self.unit})\n")
                self.stream.flush()
                self.last_line = now
                self.ended = done >= total
        self.last_pct = pct
