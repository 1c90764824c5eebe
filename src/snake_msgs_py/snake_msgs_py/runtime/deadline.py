"""Waiting with a deadline: a condition, or a service reply (resent while unanswered).

Shared by the bring-up and the tests: nothing waits without a deadline, and a timeout names
what was awaited.
"""

from __future__ import annotations

import time
from typing import Any, Callable


def wait_until(predicate: Callable[[], object], timeout_s: float, what: str,
               interval_s: float = 0.01) -> object:
    """Poll ``predicate`` until it returns a truthy value; TimeoutError naming ``what`` after timeout_s."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout_s:.1f} s waiting for {what}')
        time.sleep(interval_s)

def call_service(client: Any, request: Any, what: str, timeout_s: float = 30.0,
                 resend_s: float = 2.0, spin: Callable[[], object] | None = None) -> Any:
    """Send ``request`` on ``client`` and return the reply, sending it again every ``resend_s``.

    A server that has just been discovered may answer before its reply writer has matched
    this client (DDS discovery is per endpoint), and that reply is lost: a request that stays
    unanswered is sent again, so use it for requests that may be applied twice. ``spin`` runs
    the client's executor if nothing else does; TimeoutError naming ``what`` after timeout_s.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        future = client.call_async(request)
        try:
            wait_until(lambda: (spin is None or spin(), future.done())[1],
                       max(0.0, min(resend_s, deadline - time.monotonic())), what)
            return future.result()
        except TimeoutError:
            client.remove_pending_request(future)
            if time.monotonic() > deadline:
                raise TimeoutError(f'timed out after {timeout_s:.1f} s waiting for {what}') from None
