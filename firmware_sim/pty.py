"""Serve a simulated bus on a pseudo-terminal, so unmodified programs open it by path.

The slave end is made raw at once (a fresh pty is in cooked mode until a client configures
it) and kept open for the server's whole life: with no slave descriptor open, reads of the
master fail with EIO. A dedicated thread serves the pty: it waits on the master and reads
the host's bytes the moment they are there, and answers in the same thread, so a reply
costs no hand-over between threads. The baud a host sets on its end is read back from the
pty's termios and becomes the bus's line baud, every termios speed included: servos at
other bauds stay silent, as on a real line.

A host that discards its output right after writing (``tcflush(TCOFLUSH)`` before each
packet, as pypot's ``DxlIO`` does: harmless on a USB adapter, where the bytes are already
on the wire) loses writes on a pty, and nothing on the master side prevents it: the kernel hands a
write on the slave to the master later, from a worker thread, and the flush discards what
it has not handed over yet. Bytes the master holds survive the flush, read or not, but they
are not on the master to be read until that worker has run. Measured on Linux with 600
back-to-back writes, the share that got through varied from run to run between a few
percent and all of them, whatever the master's reader did (blocking in read or select,
spinning on read, packet mode, or no reader at all). Such hosts should use the TCP server
(``--listen``, pyserial's ``socket://``), where a flush cannot take back what was sent.
The master runs in packet mode (TIOCPKT) so the server sees such flushes: it counts those
that follow bytes from the host in ``output_flushes`` and calls ``on_output_flush``.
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
from collections.abc import Callable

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
_TIOCPKT_DATA = 0  # packet mode: the first byte of a read, 0 for data, else status bits


def pty_baudrate(fd: int) -> int:
    """The input baud set on a tty (0 for B0, the hang-up speed)."""
    speed = termios.tcgetattr(fd)[4]
    if speed == _BOTHER:
        buf = array.array("i", [0] * 64)
        fcntl.ioctl(fd, _TCGETS2, buf)
        return buf[_TERMIOS2_ISPEED]
    return _SPEEDS.get(speed, 0)


class PtyServer(StreamServer):
    """A Link served on a new pty; ``path`` is the device a host opens.

    ``on_output_flush`` is called (from the serving thread) each time the host discards its
    output after bytes of it arrived: on a pty that flush can have taken back a write.
    """

    def __init__(self, link: Link, on_output_flush: Callable[[], None] | None = None) -> None:
        super().__init__(link)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        fcntl.ioctl(self._master, termios.TIOCPKT, array.array("i", [1]))
        os.set_blocking(self._master, False)
        self.path = os.ttyname(self._slave)
        self.output_flushes = 0  # the host's output flushes that followed bytes from it
        self._on_output_flush = on_output_flush
        self._host_wrote = False  # bytes arrived since the last flush counted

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
            packet = os.read(fd, 1 << 16)
        except BlockingIOError:
            return
        except OSError as e:
            if e.errno != errno.EIO:
                raise
            time.sleep(_NO_CLIENT_PAUSE_S)  # no client: nothing to read until one opens
            return
        if not packet:
            return
        if packet[0] != _TIOCPKT_DATA:  # a status change alone: flushes, flow control
            self._on_status(packet[0])
            return
        self._host_wrote = True
        self.link.bus.baudrate = pty_baudrate(self._slave)
        self.link.write(packet[1:])

    def _on_status(self, status: int) -> None:
        if status & termios.TIOCPKT_FLUSHWRITE and self._host_wrote:
            self._host_wrote = False
            self.output_flushes += 1
            if self._on_output_flush is not None:
                self._on_output_flush()

    def _close(self) -> None:
        os.close(self._master)
        os.close(self._slave)
