"""Where the event loop stalls: a watchdog thread samples the loop thread's stack while it does not tick.

``/api/health`` and the event streams are answered on the event loop, so anything that holds the
loop (a synchronous call in an ``async`` route, encoding a big body, a lock) delays every one of
them. A tick task stamps the time every ``tick_s``; a daemon thread looks every ``tick_s`` and, while
the last stamp is older than ``stall_ms``, records the loop thread's stack
(``sys._current_frames``). When the loop ticks again, one warning names the stall's length and the
stacks it was seen in, most frequent first, so a log shows which code held the loop. It needs no
debugger and no debug mode (asyncio's ``slow_callback_duration`` log needs ``PYTHONASYNCIODEBUG``,
which slows every callback).
"""

from __future__ import annotations

import asyncio
import sys
import threading
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from gcs_planner.service import logs

_FRAMES_KEPT = 6  # the innermost frames of a sampled stack that name the holder


@dataclass
class StallRecord:
    """The stalls seen so far: how many, the longest (ms) and the stacks they were sampled in."""

    count: int = 0
    longest_ms: float = 0.0
    stacks: Counter[str] = field(default_factory=Counter)


class LoopWatch:
    """Watch the running loop for stalls longer than ``stall_ms`` (see the module's docstring).

    Parameters
    ----------
    stall_ms : float
        A gap between ticks longer than this (ms) is a stall: sampled and logged.
    tick_s : float
        How often the loop stamps the time and the watchdog looks (s).
    """

    def __init__(self, stall_ms: float, tick_s: float = 0.02):
        self.stall_ms = stall_ms
        self.tick_s = tick_s
        self.record = StallRecord()
        self._stamp = time.perf_counter()
        self._loop_thread: int | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    async def run(self) -> None:
        """The tick task: run it on the loop to watch (it starts and stops the watchdog thread)."""
        self._loop_thread = threading.get_ident()
        self._stamp = time.perf_counter()
        self._thread = threading.Thread(target=self._watch, name="loop-watch", daemon=True)
        self._thread.start()
        try:
            while True:
                self._stamp = time.perf_counter()
                await asyncio.sleep(self.tick_s)
        finally:
            self._stop.set()

    def _watch(self) -> None:
        stall: Counter[str] = Counter()
        longest_s = 0.0
        while not self._stop.wait(self.tick_s):
            lag_s = time.perf_counter() - self._stamp
            if lag_s * 1000.0 > self.stall_ms:
                frame = sys._current_frames().get(self._loop_thread or -1)
                if frame is not None:
                    stall[_stack_key(frame)] += 1
                longest_s = max(longest_s, lag_s)
            elif longest_s:
                self._report(longest_s, stall)
                stall, longest_s = Counter(), 0.0

    def _report(self, longest_s: float, stall: Counter[str]) -> None:
        rec = self.record
        rec.count += 1
        rec.longest_ms = max(rec.longest_ms, 1000.0 * longest_s)
        rec.stacks.update(stall)
        logs.warning(
            "event loop stalled",
            ms=round(1000.0 * longest_s, 1),
            samples=sum(stall.values()),
            stacks=[f"{n}× {key}" for key, n in stall.most_common(3)],
        )


def _stack_key(frame: object) -> str:
    """The innermost frames of ``frame``'s stack as one line: ``file:line function`` ← its callers."""
    summary = traceback.extract_stack(frame)[-_FRAMES_KEPT:]  # type: ignore[arg-type]
    return " ← ".join(f"{Path(f.filename).name}:{f.lineno} {f.name}" for f in reversed(summary))
