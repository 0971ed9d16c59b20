"""The serve's client over a Unix socket, against a socket that answers what a test says:
the request on the wire, the answers it reads, and what it makes of answers no serve gives.
(The serve itself answers it throughout the serve tests.)"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from gimbalctl.errors import GimbalError, StreamStoppedError
from gimbalctl.serve.client import RefusedError, ServeClient, ServeFaultError
from gimbalctl.serve.locate import RunningServe


class Answering:
    """A Unix socket that reads one request and sends ``answer`` (then closes)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.answer = b""
        self.request = b""
        self.server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.server.bind(str(path))
        self.server.listen(1)

    def serve_one(self) -> None:
        conn, _ = self.server.accept()
        with conn:
            while b"\r\n\r\n" not in self.request:
                self.request += conn.recv(4096)
            head, _, body = self.request.partition(b"\r\n\r\n")
            length = int(dict(line.split(": ", 1) for line in
                              head.decode().split("\r\n")[1:])["Content-Length"])
            while len(body) < length:
                body += conn.recv(4096)
            self.request = head + b"\r\n\r\n" + body
            conn.sendall(self.answer)

    def ask(self, answer: bytes, method: str = "GET", route: str = "/api/status",
            body: dict[str, object] | None = None) -> object:
        self.answer, self.request = answer, b""
        thread = threading.Thread(target=self.serve_one)
        thread.start()
        try:
            return ServeClient(RunningServe(str(self.path), os.getpid())).request(
                method, route, body, timeout=5.0)
        finally:
            thread.join(5.0)


@pytest.fixture
def serve() -> Iterator[Answering]:
    with tempfile.TemporaryDirectory() as folder:  # (short: a socket's path is)
        answering = Answering(Path(folder) / "s.sock")
        yield answering
        answering.server.close()


def http(status: str, data: object, extra: bytes = b"") -> bytes:
    body = json.dumps(data).encode()
    return (f"HTTP/1.1 {status}\r\nContent-Type: application/json\r\n"
            f"Content-Length: {len(body)}\r\n\r\n").encode() + body + extra


def test_a_request_goes_out_as_http_and_its_json_comes_back(serve: Answering) -> None:
    answer = serve.ask(http("200 OK", {"joints_deg": {"pan": 1.5}}, extra=b"trailing"),
                       "POST", "/api/goto", {"euler": [1, 2, 3]})
    assert answer == {"joints_deg": {"pan": 1.5}}  # (what follows the length is not read)
    head, _, body = serve.request.partition(b"\r\n\r\n")
    lines = head.decode().split("\r\n")
    assert lines[0] == "POST /api/goto HTTP/1.1"
    assert {"Host: localhost", "Connection: close", "Content-Type: application/json",
            f"Content-Length: {len(body)}"} <= set(lines[1:])
    assert json.loads(body) == {"euler": [1, 2, 3]}


def test_refusals_and_faults_are_the_errors_they_name(serve: Answering) -> None:
    with pytest.raises(RefusedError, match=r"^euler: needs 3 numbers$"):
        serve.ask(http("400 Bad Request", {"error": "euler: needs 3 numbers"}))
    with pytest.raises(StreamStoppedError, match="stopped"):
        serve.ask(http("409 Conflict", {"error": "the stream was stopped",
                                        "stream_stopped": True}))
    with pytest.raises(ServeFaultError, match="servo 2"):
        serve.ask(http("409 Conflict", {"error": "servo 2 (tilt) overheated"}))
    with pytest.raises(GimbalError, match="answered /api/status with HTTP 404"):
        serve.ask(http("404 Not Found", {"error": "no such route"}))


@pytest.mark.parametrize("answer", [b"", b"garbage\r\n\r\n{}", b"HTTP/1.1 OK\r\n\r\n{}",
                                    b"HTTP/1.1 200 OK\r\nContent-Length: 9\r\n\r\n{\"a\": "])
def test_an_answer_no_serve_gives_is_a_lost_serve(serve: Answering, answer: bytes) -> None:
    with pytest.raises(ServeFaultError, match="lost the serve"):
        serve.ask(answer)
