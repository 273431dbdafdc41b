# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Show a mission's progress: a tqdm bar on simulated time on a TTY, plain lines otherwise."""

import sys
from typing import Mapping, Optional, TextIO

from tqdm import tqdm


def status_text(phase: str, delivered: int, n_objects: int, roles: Mapping[str, str]) -> str:
    """Return ``phase | delivered k/n | robot1:leader robot2:follower``."""
    role_text = ' '.join(f'{rid}:{role}' for rid, role in sorted(roles.items()))
    return f'{phase} | delivered {delivered}/{n_objects} | {role_text}'.rstrip()


class Progress:
    """
    Render progress; call :meth:`update` often, it throttles itself.

    :param total_s: the simulated time limit (the bar's end)
    :param stream: where to write (default stderr)
    :param enabled: false for ``--quiet``
    :param tty: force the bar (true) or the line log (false); default: ``stream.isatty()``
    :param bar_period_s: wall time between two bar refreshes
    :param log_period_s: wall time between two plain lines
    """

    def __init__(self, total_s: float, *, stream: Optional[TextIO] = None, enabled: bool = True,
                 tty: Optional[bool] = None, bar_period_s: float = 0.25,
                 log_period_s: float = 5.0) -> None:
        self.total_s = float(total_s)
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = self.stream.isatty() if tty is None else tty
        self.bar_period_s = bar_period_s
        self.log_period_s = log_period_s
        self._bar = None
        self._last_wall: Optional[float] = None
        self._last_status = ''
        self.lines = 0
        if enabled and self.tty:
            self._bar = tqdm(total=round(self.total_s, 2), unit='s', unit_scale=False,
                             desc='mission', file=self.stream, dynamic_ncols=True,
                             bar_format='{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.0f} s '
                             'sim [{elapsed}<{remaining}]{postfix}')

    def update(self, wall_s: float, sim_time_s: float, status: str, *,
               force: bool = False) -> None:
        """Show simulated time ``sim_time_s`` and ``status`` (throttled by wall time)."""
        if not self.enabled:
            return
        period = self.bar_period_s if self._bar is not None else self.log_period_s
        changed = status != self._last_status
        due = self._last_wall is None or wall_s - self._last_wall >= period
        if not (force or due or (changed and self._bar is None)):
            return
        self._last_wall = wall_s
        self._last_status = status
        if self._bar is not None:
            self._bar.n = round(min(sim_time_s, self.total_s), 2)
            self._bar.set_postfix_str(status, refresh=False)
            self._bar.refresh()
        else:
            self.stream.write(f'[mission] t = {sim_time_s:7.1f} / {self.total_s:g} s sim | '
                              f'{status}\n')
            self.stream.flush()
            self.lines += 1

    def message(self, text: str) -> None:
        """Write one line without breaking the bar."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            self.stream.write(text + '\n')
            self.stream.flush()

    def close(self) -> None:
        """Close the bar (idempotent)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
