"""Serve a simulated bus on a pseudo-terminal, so unmodified programs open it by path.

The slave end is made raw at once (a fresh pty is in cooked mode until a client configures
it) and kept open for the server's whole life: with no slave descriptor open, reads of the
master fail with EIO. The baud a host sets on its end is read back from the pty's termios and
becomes the bus's line baud, so servos at other bauds stay silent, as on a real line.
"""

from __future__ import annotations

import array
import contextlib
import errno
import fcntl
import os
import termios
import time
import tty

from firmware_sim.link import Link
from firmware_sim.server import StreamServer

# Linux termios2, as pyserial uses it for bauds without a B constant (asm-generic/ioctls.h).
_TCGETS2 = 0x802C542A
_BOTHER = 0o010000
_TERMIOS2_ISPEED = 9
_SPEEDS = {
    getattr(termios, f"B{n}"): n
    for n in (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
              1000000, 1152000, 1500000, 2000000, 2500000, 3000000, 3500000, 4000000)
    if hasattr(termios, f"B{n}")
}
_NO_CLIENT_PAUSE_S = 0.01


def pty_baudrate(fd: int) -> int | None:
    """The input baud set on a tty, or None if it is not one the simulator knows."""
    speed = termios.tcgetattr(fd)[4]
    if speed in _SPEEDS:
        return _SPEEDS[speed]
    if speed == _BOTHER:
        buf = array.array("i", [0] * 64)
        fcntl.ioctl(fd, _TCGETS2, buf)
        return buf[_TERMIOS2_ISPEED]
    return None


class PtyServer(StreamServer):
    """A Link served on a new pty; ``path`` is the device a host opens."""

    def __init__(self, link: Link) -> None:
        super().__init__(link)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)

    def _inputs(self) -> list[int]:
        return [self._master]

    def _on_readable(self, fd: int) -> None:
        try:
            data = os.read(fd, 1 << 16)
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            time.sleep(_NO_CLIENT_PAUSE_S)  # no client: nothing to read until one opens
            return
        baud = pty_baudrate(self._slave)
        if baud is not None:
            self.link.bus.baudrate = baud
        self.link.write(data)

    def _send(self, data: bytes) -> None:
        with contextlib.suppress(BlockingIOError):  # nobody reads the line: bytes are lost
            os.write(self._master, data)

    def _close(self) -> None:
        os.close(self._master)
        os.close(self._slave)
