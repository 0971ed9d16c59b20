"""Serve a simulated bus on a TCP port, for pyserial's ``socket://host:port``.

One host at a time, as on a serial line: a second connection is closed at once. The host's
baud is not carried over TCP, so the line stays at the bus's baud. A host that stops reading
is dropped once its unread replies pass ``server.MAX_PENDING``, so it cannot stall the
server. Binds to 127.0.0.1 unless told otherwise.
"""

from __future__ import annotations

import contextlib
import socket

from firmware_sim.link import Link
from firmware_sim.server import StreamServer

_DRAIN_READS = 16  # reads of the host's last bytes on close (a flooding host gets a reset)


class TcpServer(StreamServer):
    """A Link served on a listening socket; ``url`` is what a host passes to pyserial."""

    def __init__(self, link: Link, host: str = "127.0.0.1", port: int = 0) -> None:
        super().__init__(link)
        self._listener = socket.create_server((host, port))
        self._client: socket.socket | None = None
        self.host, self.port = self._listener.getsockname()[:2]
        self.url = f"socket://{self.host}:{self.port}"

    def _inputs(self) -> list[int]:
        fds = [self._listener.fileno()]
        return fds if self._client is None else [*fds, self._client.fileno()]

    def _output(self) -> int | None:
        return None if self._client is None else self._client.fileno()

    def _on_readable(self, fd: int) -> None:
        if fd == self._listener.fileno():
            conn, _ = self._listener.accept()
            if self._client is None:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                conn.setblocking(False)
                self._client = conn
            else:
                conn.close()  # the line is taken
            return
        if self._client is None:
            return
        try:
            data = self._client.recv(1 << 16)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if data:
            self.link.write(data)
        else:
            self._drop_host()

    def _drop_host(self) -> None:
        super()._drop_host()
        if self._client is not None:
            self._client.close()
            self._client = None

    def _close(self) -> None:
        if self._client is not None:  # read what the host sent last (closing with unread
            with contextlib.suppress(OSError):  # bytes resets the connection), within bounds
                for _ in range(_DRAIN_READS):
                    if not self._client.recv(1 << 16):
                        break
        self._drop_host()
        with contextlib.suppress(OSError):
            self._listener.close()
