"""Serve a simulated bus on a pseudo-terminal, so unmodified programs open it by path.

The slave end is made raw at once (a fresh pty is in cooked mode until a client configures
it) and kept open for the server's whole life: with no slave descriptor open, reads of the
master fail with EIO. A dedicated thread serves the pty: it waits on the master and reads
the host's bytes the moment they are there, and answers in the same thread, so a reply
costs no hand-over between threads. A host that flushes its output right after writing
(``tcflush(TCOFLUSH)``, fine on a USB adapter where the bytes are already on the wire)
loses only what the kernel had not yet handed to the master, as little as a pty allows:
bytes the master holds survive the flush, read or not. The
baud a host sets on its end is read back from the pty's termios and becomes the bus's line
baud, every termios speed included: servos at other bauds stay silent, as on a real line.
"""

from __future__ import annotations

import array
import errno
import fcntl
import os
import re
import termios
import threading
import time
import tty

from firmware_sim.link import Link
from firmware_sim.server import StreamServer

# Linux termios2, as pyserial uses it for bauds without a B constant (asm-generic/ioctls.h).
_TCGETS2 = 0x802C542A
_BOTHER = 0o010000
_TERMIOS2_ISPEED = 9
_SPEEDS = {getattr(termios, name): int(name[1:]) for name in dir(termios)
           if re.fullmatch(r"B\d+", name)}
_NO_CLIENT_PAUSE_S = 0.01
_STOP_POLL_S = 0.05  # how often the waiting thread looks whether the reader has ended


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

    def _inputs(self) -> list[int]:
        return [self._master]

    def _output(self) -> int | None:
        return self._master

    def serve_forever(self) -> None:
        """Serve from a thread of its own, which reads the pty the moment the host's bytes
        are there (the caller's thread only waits, and takes signals)."""
        reader = threading.Thread(target=super().serve_forever, name="PtyReader", daemon=True)
        reader.start()
        while reader.is_alive():
            reader.join(_STOP_POLL_S)

    def _on_readable(self, fd: int) -> None:
        try:
            data = os.read(fd, 1 << 16)
        except BlockingIOError:
            return
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            time.sleep(_NO_CLIENT_PAUSE_S)  # no client: nothing to read until one opens
            return
        self.link.bus.baudrate = pty_baudrate(self._slave)
        self.link.write(data)

    def _close(self) -> None:
        os.close(self._master)
        os.close(self._slave)
