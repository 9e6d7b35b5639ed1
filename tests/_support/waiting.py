"""Polling until a condition holds, with a failure that says what was awaited and what was seen.

One implementation for every suite: sync (threads, subprocesses, the browser) and async
(tests on the event loop). A timeout raises ``WaitTimeoutError``, a ``TimeoutError``, so
fixtures can tell "never became ready" from other failures.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")
POLL_S = 0.05


class WaitTimeoutError(TimeoutError):
    """The awaited condition did not hold in time; the message names it."""


def _message(what: str, timeout_s: float, last: object, error: BaseException | None) -> str:
    seen = f"last error: {type(error).__name__}: {error}" if error else f"last value: {last!r}"
    return f"{what}: not within {timeout_s:g} s ({seen})"


def wait_for(
    predicate: Callable[[], T],
    timeout_s: float,
    what: str,
    *,
    poll_s: float = POLL_S,
    retry_on: tuple[type[Exception], ...] = (),
    check: Callable[[], None] | None = None,
    detail: Callable[[], str] | None = None,
) -> T:
    """Poll ``predicate()`` until it returns something truthy, and return that.

    ``retry_on``: exceptions of the predicate that mean "not yet" (a service still starting).
    ``check``: called every poll; raises to give up early (a watched process exited).
    ``detail``: appended to the timeout's message (service logs, say).
    """
    deadline = time.monotonic() + timeout_s
    last: object = None
    error: Exception | None = None
    while True:
        try:
            last = predicate()
            error = None
        except retry_on as exc:
            error = exc
        else:
            if last:
                return last
        if check is not None:
            check()
        if time.monotonic() >= deadline:
            extra = f"\n{detail()}" if detail is not None else ""
            raise WaitTimeoutError(_message(what, timeout_s, last, error) + extra)
        time.sleep(poll_s)


async def wait_for_async(
    predicate: Callable[[], T], timeout_s: float, what: str, *, poll_s: float = POLL_S
) -> T:
    """``wait_for`` for a test on the event loop: sleeps with ``asyncio.sleep``."""
    deadline = time.monotonic() + timeout_s
    while True:
        last = predicate()
        if last:
            return last
        if time.monotonic() >= deadline:
            raise WaitTimeoutError(_message(what, timeout_s, last, None))
        await asyncio.sleep(poll_s)
