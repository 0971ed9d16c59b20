"""Serve a simulated bus on a pseudo-terminal, so unmodified programs open it by path.

The slave end is made raw at once (a fresh pty is in cooked mode until a client configures
it) and kept open for the server's whole life: with no slave descriptor open, reads of the
master fail with EIO. A dedicated thread reads the master as soon as the host's bytes are
there and only queues them (the serving loop hands them to the bus), so it is never held up
by the bus: a host that flushes its output right after writing (``tcflush(TCOFLUSH)``, fine
on a USB adapter where the bytes are already on the wire) loses only what the kernel had not
yet handed to the master, as little as a pty allows. The
baud a host sets on its end is read back from the pty's termios and becomes the bus's line
baud, every termios speed included: servos at other bauds stay silent, as on a real line.
"""

from __future__ import annotations

import array
import errno
import fcntl
import os
import re
import select
import termios
import threading
import time
import tty
from collections import deque

from firmware_sim.link import Link
from firmware_sim.server import StreamServer

# Linux termios2, as pyserial uses it for bauds without a B constant (asm-generic/ioctls.h).
_TCGETS2 = 0x802C542A
_BOTHER = 0o010000
_TERMIOS2_ISPEED = 9
_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
           if re.fullmatch(r"B\d+", name)}
_NO_CLIENT_PAUSE_S = 0.01
_STOP_POLL_S = 0.05  # how often the reader thread looks whether the server is stopping


def pty_baudrate(fd: int) -> int:
    """The input baud set on a tty (0 for B0, the hang-up speed)."""
    speed = termios.tcgetattr(fd)[4]
    if speed == _BOTHER:
        buf = array.array("i", [0] * 64)
        fcntl.ioctl(fd, _TCGETS2, buf)
        return buf[_TERMIOS2_ISPEED]
    return _SPEEDS.get(speed, 0)


class PtyServer(StreamServer):
    """A Link served on a new pty; ``path`` is the device a host opens."""

    def __init__(self, link: Link) -> None:
        super().__init__(link)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self._reader: threading.Thread | None = None
        self._incoming: deque[tuple[int, bytes]] = deque()  # (line baud, bytes) from the host

    def _inputs(self) -> list[int]:
        return []  # the reader thread takes the host's bytes

    def _output(self) -> int | None:
        return self._master

    def serve_forever(self) -> None:
        self._reader = threading.Thread(target=self._read_host, name="PtyReader", daemon=True)
        self._reader.start()
        super().serve_forever()

    def _read_host(self) -> None:
        """Hand the host's bytes to the link the moment they arrive."""
        while not self._stopping:
            ready, _, _ = select.select([self._master], [], [], _STOP_POLL_S)
            if not ready:
                continue
            try:
                data = os.read(self._master, 1 << 16)
            except BlockingIOError:
                continue
            except OSError as e:
                if e.errno != errno.EIO:
                    raise
                time.sleep(_NO_CLIENT_PAUSE_S)  # no client: nothing to read until one opens
                continue
            self._incoming.append((pty_baudrate(self._slave), data))
            self.wake()

    def _pump(self) -> None:
        while self._incoming:
            baud, data = self._incoming.popleft()
            self.link.bus.baudrate = baud
            self.link.write(data)

    def _close(self) -> None:
        self._stopping = True
        if self._reader is not None:
            self._reader.join()
            self._reader = None
        os.close(self._master)
        os.close(self._slave)
