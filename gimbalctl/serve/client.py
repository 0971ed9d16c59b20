"""Requests to a running serve's API over its Unix socket (standard library http.client).

What every CLI path through a serve shares: ``RemoteGimbal`` for the commands, and the
lean ``status`` (``cli.lean``), which imports this and nothing heavier.
"""

from __future__ import annotations

import http.client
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


class _UnixConnection(http.client.HTTPConnection):
    """HTTP over a Unix socket."""

    def __init__(self, path: str, timeout: float | None) -> None:
        super().__init__("localhost", timeout=timeout)
        self._path = path

    def connect(self) -> None:
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(self.timeout)
        self.sock.connect(self._path)


class ServeClient:
    """JSON requests to one running serve."""

    def __init__(self, serve: RunningServe) -> None:
        self.serve = serve

    def request(self, method: str, route: str, body: dict[str, Any] | None = None,
                timeout: float | None = 30.0) -> Any:
        """The answer's JSON; a 400 raises RefusedError, a 409 ServeFaultError."""
        conn = _UnixConnection(self.serve.path, timeout)
        try:
            conn.request(method, route, body=None if body is None else json.dumps(body),
                         headers={"Content-Type": "application/json"})
            response = conn.getresponse()
            data = json.loads(response.read() or b"null")
        except (OSError, http.client.HTTPException, json.JSONDecodeError) as exc:
            raise ServeFaultError(f"lost the serve (pid {self.serve.pid}) on "
                                  f"{self.serve.path}: {exc}") from None
        finally:
            conn.close()
        if response.status == 400:
            raise RefusedError(data["error"])
        if response.status == 409:
            if data.get("stream_stopped"):
                raise StreamStoppedError(data["error"])
            raise ServeFaultError(data["error"])
        if response.status != 200:
            raise GimbalError(f"the serve (pid {self.serve.pid}) answered {route} with "
                              f"HTTP {response.status}")
        return data
