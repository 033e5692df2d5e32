"""The alerts' webhook of ``--alert-webhook``: JSON POSTs from a thread of their own."""

from __future__ import annotations

import json
import queue
import threading
import urllib.request
from collections.abc import Callable


class Webhook:
    """POSTs alerts as JSON from a thread of its own, in order; a failure is logged once and the alert
    dropped, so a dead or slow endpoint never holds up the run."""

    def __init__(self, url: str, log: Callable[[str], None], timeout_s: float = 5.0) -> None:
        self.url, self.log, self.timeout_s = url, log, timeout_s
        self.failed = False
        self.sent = 0
        self._queue: queue.Queue[dict | None] = queue.Queue(maxsize=1000)
        self._thread = threading.Thread(target=self._run, name="crowdtrack-webhook", daemon=True)
        self._thread.start()

    def post(self, body: dict) -> None:
        """Queue one alert (dropped when 1000 are already waiting)."""
        try:
            self._queue.put_nowait(body)
        except queue.Full:
            pass

    def _run(self) -> None:
        while (body := self._queue.get()) is not None:
            request = urllib.request.Request(self.url, data=json.dumps(body).encode(), method="POST",
                                             headers={"Content-Type": "application/json"})
            try:
                with urllib.request.urlopen(request, timeout=self.timeout_s) as response:  # noqa: S310 (http(s) only)
                    response.read()
                self.sent += 1
            except (OSError, ValueError) as err:
                if not self.failed:
                    self.failed = True
                    self.log(f"warning: --alert-webhook {self.url}: {err} (alerts are still in alerts.jsonl; "
                             "later failures are not reported)")

    def close(self, wait_s: float = 5.0) -> None:
        """Send what is queued (for at most ``wait_s``), then stop."""
        self._queue.put(None)
        self._thread.join(wait_s)
