"""Requests to a running serve's API over its Unix socket.

What every CLI path through a serve shares: ``RemoteGimbal`` for the commands, and the
lean ``status`` (``cli.lean``), which imports this and nothing heavier.  One request per
connection, HTTP/1.1 with ``Connection: close``, written out here: the standard library's
http.client brings in its e-mail header parser and ssl, 27 ms of a 50 ms status.
"""

from __future__ import annotations

import json
import socket

from gimbalctl.errors import BusError, GimbalError, StreamStoppedError
from gimbalctl.serve.locate import RunningServe

TYPE_CHECKING = False  # (no typing import: see cli.lean)
if TYPE_CHECKING:
    from typing import Any


class RefusedError(GimbalError, ValueError):
    """The serve refused the request as bad input (its 400): nothing moved."""


class ServeFaultError(BusError):
    """The serve reported a fault (its 409), or went away mid-request."""


class _ProtocolError(Exception):
    """An answer that is not HTTP as the serve speaks it."""


def _exchange(path: str, method: str, route: str, body: bytes | None,
              timeout: float | None) -> tuple[int, bytes]:
    """(status, body) of one request over the Unix socket at ``path``."""
    head = (f"{method} {route} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n"
            f"Content-Type: application/json\r\nContent-Length: {len(body or b'')}\r\n\r\n")
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        sock.settimeout(timeout)
        sock.connect(path)
        sock.sendall(head.encode("ascii") + (body or b""))
        chunks = []
        while chunk := sock.recv(65536):
            chunks.append(chunk)
    answer = b"".join(chunks)
    top, _, content = answer.partition(b"\r\n\r\n")
    lines = top.decode("latin-1").split("\r\n")
    words = lines[0].split(" ", 2)
    if len(words) < 2 or not words[0].startswith("HTTP/") or not words[1].isdigit():
        raise _ProtocolError(f"not an HTTP answer: {lines[0][:60]!r}")
    headers = {k.strip().lower(): v.strip() for k, _, v in
               (line.partition(":") for line in lines[1:])}
    if "content-length" in headers:  # (the serve's JSON answers all say their length)
        content = content[:int(headers["content-length"])]
    return int(words[1]), content


class ServeClient:
    """JSON requests to one running serve."""

    def __init__(self, serve: RunningServe) -> None:
        self.serve = serve

    def request(self, method: str, route: str, body: dict[str, Any] | None = None,
                timeout: float | None = 30.0) -> Any:
        """The answer's JSON; a 400 raises RefusedError, a 409 ServeFaultError."""
        try:
            status, content = _exchange(self.serve.path, method, route,
                                        None if body is None else json.dumps(body).encode(),
                                        timeout)
            data = json.loads(content or b"null")
        except (OSError, ValueError, _ProtocolError) as exc:  # (JSONDecodeError: ValueError)
            raise ServeFaultError(f"lost the serve (pid {self.serve.pid}) on "
                                  f"{self.serve.path}: {exc}") from None
        if status == 400:
            raise RefusedError(data["error"])
        if status == 409:
            if data.get("stream_stopped"):
                raise StreamStoppedError(data["error"])
            raise ServeFaultError(data["error"])
        if status != 200:
            raise GimbalError(f"the serve (pid {self.serve.pid}) answered {route} with "
                              f"HTTP {status}")
        return data
