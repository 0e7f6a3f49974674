"""The event-loop watchdog: a stall is logged with the stack that held the loop."""

from __future__ import annotations

import asyncio
import time

from gcs_planner.service.loopwatch import LoopWatch


def _hold_the_loop_s(seconds: float) -> None:
    time.sleep(seconds)  # what a synchronous call inside an async route does to the loop


async def _watched(watch: LoopWatch) -> None:
    task = asyncio.create_task(watch.run())
    await asyncio.sleep(0.1)
    _hold_the_loop_s(1.0)
    await asyncio.sleep(0.3)  # the loop ticks again: the stall is reported
    task.cancel()


def test_a_stall_is_recorded_with_the_function_that_held_the_loop() -> None:
    watch = LoopWatch(stall_ms=200.0)
    asyncio.run(_watched(watch))
    assert watch.record.count == 1
    assert watch.record.longest_ms >= 200.0
    (stack, _), *_ = watch.record.stacks.most_common(1)
    assert "_hold_the_loop_s" in stack and "_watched" in stack, stack


def test_a_loop_that_keeps_ticking_records_nothing() -> None:
    watch = LoopWatch(stall_ms=2000.0)  # far above what a loaded machine's scheduling alone adds

    async def busy_but_yielding() -> None:
        task = asyncio.create_task(watch.run())
        for _ in range(20):
            await asyncio.sleep(0.02)
        task.cancel()

    asyncio.run(busy_but_yielding())
    assert watch.record.count == 0
