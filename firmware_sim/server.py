"""The real-time serving loop shared by the pty and TCP transports.

One thread (or the caller's) waits with ``select`` on the host's descriptors, hands what the
host sends to the ``Link``, and writes the replies back as they arrive on the simulated wire.
A pipe wakes the loop to stop it, so ``request_stop`` is safe from a signal handler.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
from types import TracebackType

from firmware_sim.link import Link


class StreamServer:
    """Serve a Link to a host over file descriptors; subclasses say which and how."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._wake_r, self._wake_w = os.pipe()
        self._stopping = False
        self._thread: threading.Thread | None = None

    def _inputs(self) -> list[int]:
        """Descriptors to watch for the host's bytes or connections."""
        raise NotImplementedError

    def _on_readable(self, fd: int) -> None:
        """Handle a readable descriptor (typically: read it, ``self.link.write`` the bytes)."""
        raise NotImplementedError

    def _send(self, data: bytes) -> None:
        """Deliver reply bytes to the host (drop them if no host is there)."""
        raise NotImplementedError

    def _close(self) -> None:
        """Release the transport's own descriptors."""
        raise NotImplementedError

    def serve_forever(self) -> None:
        """Serve until ``request_stop``; then release everything."""
        try:
            while not self._stopping:
                due = self.link.next_arrival()
                timeout = None if due is None else max(0.0, due - self.link.clock.now())
                ready, _, _ = select.select([*self._inputs(), self._wake_r], [], [], timeout)
                for fd in ready:
                    if fd != self._wake_r:
                        self._on_readable(fd)
                if data := self.link.read(1 << 16):
                    self._send(data)
        finally:
            self._release()

    def _release(self) -> None:
        if self._wake_r < 0:
            return
        self._close()
        self.link.close()
        os.close(self._wake_r)
        os.close(self._wake_w)
        self._wake_r = self._wake_w = -1

    def request_stop(self) -> None:
        """Ask the loop to end (async-signal-safe)."""
        self._stopping = True
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

    def start(self) -> None:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.serve_forever, name=type(self).__name__)
        self._thread.start()

    def stop(self) -> None:
        """Stop serving (waiting for the background thread, if any) and release everything."""
        self.request_stop()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        self._release()

    def __enter__(self) -> StreamServer:
        self.start()
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
