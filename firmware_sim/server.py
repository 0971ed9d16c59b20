"""The real-time serving loop shared by the pty and TCP transports.

One thread (or the caller's) waits with ``select`` on the host's descriptors, hands what the
host sends to the ``Link``, and writes the replies back as they arrive on the simulated wire.
Replies go out without blocking: what the host has not taken yet waits in a buffer, and a
host that lets more than ``MAX_PENDING`` bytes pile up is dropped (a real line does not wait
for a reader either). A pipe wakes the loop, so ``request_stop`` is safe from a signal
handler and a reader thread can say new bytes are on the wire.
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import threading
from types import TracebackType

from firmware_sim.link import Link

MAX_PENDING = 1 << 16  # reply bytes a host may leave unread before it is dropped


_PR_SET_TIMERSLACK = 29  # linux/prctl.h


def _precise_timeouts() -> None:
    """Let this thread's waits end on time: Linux lets a timeout run up to 50 µs late (the
    timer slack) to save wake-ups, which would deliver every reply that much after its last
    byte arrived on the simulated wire.  Elsewhere, waits stay as they are."""
    if sys.platform != "linux":
        return
    import ctypes  # only a serving process needs it

    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)


class StreamServer:
    """Serve a Link to a host over file descriptors; subclasses say which and how."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        self._stopping = False
        self._thread: threading.Thread | None = None
        self._pending = bytearray()  # reply bytes the host has not taken yet

    def _inputs(self) -> list[int]:
        """Descriptors to watch for the host's bytes or connections."""
        raise NotImplementedError

    def _on_readable(self, fd: int) -> None:
        """Handle a readable descriptor (typically: read it, ``self.link.write`` the bytes)."""
        raise NotImplementedError

    def _output(self) -> int | None:
        """The descriptor replies go to, or None if no host is there."""
        raise NotImplementedError

    def _drop_host(self) -> None:
        """The host stopped taking replies: let it go (the next one starts afresh)."""
        self._pending.clear()

    def _close(self) -> None:
        """Release the transport's own descriptors."""
        raise NotImplementedError

    def serve_forever(self) -> None:
        """Serve until ``request_stop``; then release everything."""
        _precise_timeouts()
        try:
            while not self._stopping:
                due = self.link.next_arrival()
                timeout = None if due is None else max(0.0, due - self.link.clock.now())
                out = self._output()
                writers = [out] if out is not None and self._pending else []
                ready, _, _ = select.select([*self._inputs(), self._wake_r], writers, [],
                                            timeout)
                for fd in ready:
                    if fd == self._wake_r:
                        with contextlib.suppress(BlockingIOError):
                            os.read(self._wake_r, 512)
                    else:
                        self._on_readable(fd)
                if data := self.link.read(1 << 16):
                    self._pending += data
                if self._pending:
                    self._flush()
        finally:
            self._release()

    def _flush(self) -> None:
        """Hand the host what it will take now; drop a host that lets replies pile up."""
        out = self._output()
        if out is None:
            self._pending.clear()
            return
        try:
            sent = os.write(out, self._pending)
        except BlockingIOError:
            sent = 0
        except OSError:
            self._drop_host()
            return
        del self._pending[:sent]
        if len(self._pending) > MAX_PENDING:
            self._drop_host()

    def wake(self) -> None:
        """Make the loop look at the wire again (async-signal-safe)."""
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"x")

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
        self.wake()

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
