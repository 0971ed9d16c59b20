"""Serve's TCP guard: loopback names only, same origin only, the token where one is set.

A real aiohttp server on a real socket, with real HTTP and WebSocket clients; the routes
behind the guard are stand-ins, as the guard is what is under test here.
"""

from __future__ import annotations

import asyncio
import os
import re
import socket
import subprocess
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import aiohttp
import pytest
from aiohttp import web

from gimbalctl.errors import ConfigError
from gimbalctl.serve.security import Access, is_loopback, protect, read_token
from tests.gimbalctl.panel_browser import SERVE_COMMAND, Serve

TOKEN = "s3cret-token-for-the-tests"


async def _status(request: web.Request) -> web.Response:
    return web.json_response({"ok": True})


async def _stream(request: web.Request) -> web.WebSocketResponse:
    ws = web.WebSocketResponse()
    await ws.prepare(request)
    await ws.send_json({"ok": True})
    await ws.close()
    return ws


async def _page(request: web.Request) -> web.Response:
    return web.Response(text="<!doctype html>", content_type="text/html")


def _app(access: Access) -> web.Application:
    app = web.Application()
    app.router.add_get("/api/status", _status)
    app.router.add_post("/api/stop", _status)
    app.router.add_get("/api/stream", _stream)
    app.router.add_get("/", _page)
    protect(app, access)
    return app


Probe = Callable[[aiohttp.ClientSession, str], Awaitable[Any]]


def _against(access_host: str, token: str | None, probe: Probe) -> Any:
    """Run ``probe(session, base_url)`` against a guarded server on a loopback port."""

    async def main() -> Any:
        runner = web.AppRunner(_app(Access(access_host, token)))
        await runner.setup()
        await web.TCPSite(runner, "127.0.0.1", 0).start()  # the port is read off the socket
        port = runner.addresses[0][1]
        try:
            async with aiohttp.ClientSession() as session:
                return await probe(session, f"http://127.0.0.1:{port}")
        finally:
            await runner.cleanup()

    return asyncio.run(main())


def _get(path: str, **headers: str) -> Probe:
    async def probe(session: aiohttp.ClientSession, base: str) -> tuple[int, Any]:
        async with session.get(base + path, headers=headers) as r:
            return r.status, await r.json() if r.content_type == "application/json" else None

    return probe


def test_loopback_same_origin_passes_without_a_token() -> None:
    status, body = _against("127.0.0.1", None, _get("/api/status"))
    assert (status, body) == (200, {"ok": True})


@pytest.mark.parametrize("headers", [
    {"Origin": "http://evil.example"},
    {"Origin": "http://127.0.0.1:1"},  # same host, another port: another origin
    {"Origin": "null"},
    {"Sec-Fetch-Site": "cross-site"},
    {"Sec-Fetch-Site": "same-site"},
])
def test_other_origins_are_refused(headers: dict[str, str]) -> None:
    status, body = _against("127.0.0.1", None, _get("/api/status", **headers))
    assert status == 403
    assert body["error"] == "requests from other web pages are refused"


def test_the_same_origin_named_by_the_browser_passes() -> None:
    async def probe(session: aiohttp.ClientSession, base: str) -> int:
        async with session.post(base + "/api/stop", json={},
                                headers={"Origin": base, "Sec-Fetch-Site": "same-origin"}) as r:
            return r.status

    assert _against("127.0.0.1", None, probe) == 200


def test_a_loopback_bind_refuses_other_host_names() -> None:
    # DNS rebinding: a page on evil.example whose name now points at 127.0.0.1
    status, body = _against("127.0.0.1", None, _get("/api/status", Host="evil.example:80"))
    assert status == 421
    assert "evil.example:80" in body["error"]
    assert _against("127.0.0.1", None, _get("/", Host="evil.example"))[0] == 421
    assert _against("127.0.0.1", None, _get("/", Host="127.0.0.1.evil.example:80"))[0] == 421


@pytest.mark.parametrize("host", ["localhost", "localhost:9090", "127.0.0.1:9090", "[::1]:8080",
                                  "LOCALHOST:8080"])
def test_a_loopback_bind_answers_loopback_names_on_any_port(host: str) -> None:
    # another port: a tunnel (ssh -L 9090:127.0.0.1:8080) or a relay forwards it
    assert _against("127.0.0.1", None, _get("/api/status", Host=host))[0] == 200


@pytest.mark.parametrize("headers", [{}, {"Authorization": "Bearer wrong-token-wrong-token"},
                                     {"Authorization": f"Basic {TOKEN}"}])
def test_the_api_needs_the_token(headers: dict[str, str]) -> None:
    status, body = _against("0.0.0.0", TOKEN, _get("/api/status", **headers))
    assert status == 401
    assert "access token" in body["error"]


@pytest.mark.parametrize("value", [b"Bearer \xff\xfe\xfd", "Bearer ☃".encode(),
                                   b"Bearer \x80" + TOKEN.encode()])
def test_an_authorization_header_of_bytes_that_are_not_ascii_is_401(value: bytes) -> None:
    """Sent as raw bytes (aiohttp's own client would not): refused, never a 500."""
    async def probe(session: aiohttp.ClientSession, base: str) -> bytes:
        host, port = base.removeprefix("http://").split(":")
        reader, writer = await asyncio.open_connection(host, int(port))
        writer.write(b"GET /api/status HTTP/1.1\r\nHost: " + host.encode()
                     + b"\r\nAuthorization: " + value + b"\r\nConnection: close\r\n\r\n")
        await writer.drain()
        answer = await reader.read()
        writer.close()
        return answer

    answer = _against("0.0.0.0", TOKEN, probe)
    assert answer.startswith(b"HTTP/1.1 401 "), answer[:200]


def test_the_token_opens_the_api_and_the_page_needs_none() -> None:
    assert _against("0.0.0.0", TOKEN, _get("/api/status", Authorization=f"Bearer {TOKEN}")) \
        == (200, {"ok": True})
    assert _against("0.0.0.0", TOKEN, _get(f"/api/status?token={TOKEN}"))[0] == 200
    assert _against("0.0.0.0", TOKEN, _get("/"))[0] == 200
    # any name reaches a non-loopback bind: the token guards it
    assert _against("0.0.0.0", TOKEN, _get("/", Host="rig.local:8080"))[0] == 200


def _websocket(query: str, **headers: str) -> Probe:
    async def probe(session: aiohttp.ClientSession, base: str) -> Any:
        try:
            async with session.ws_connect(base + "/api/stream" + query, headers=headers) as ws:
                return await ws.receive_json()
        except aiohttp.WSServerHandshakeError as exc:
            return exc.status

    return probe


def test_the_websocket_needs_the_token_and_the_same_origin() -> None:
    assert _against("0.0.0.0", TOKEN, _websocket(f"?token={TOKEN}")) == {"ok": True}
    assert _against("0.0.0.0", TOKEN, _websocket("")) == 401
    assert _against("0.0.0.0", TOKEN, _websocket("?token=nope")) == 401
    assert _against("0.0.0.0", TOKEN,
                    _websocket(f"?token={TOKEN}", Origin="http://evil.example")) == 403
    assert _against("127.0.0.1", None, _websocket("", Origin="http://evil.example")) == 403


def test_the_unix_socket_is_not_guarded(tmp_path: Path) -> None:
    async def main() -> tuple[int, int]:
        runner = web.AppRunner(_app(Access("127.0.0.1", TOKEN)))
        await runner.setup()
        path = str(tmp_path / "api.sock")
        await web.UnixSite(runner, path).start()
        try:
            async with aiohttp.ClientSession(connector=aiohttp.UnixConnector(path)) as session:
                async with session.get("http://localhost/api/status") as r:
                    plain = r.status
                async with session.get("http://evil.example/api/status",
                                       headers={"Origin": "http://evil.example"}) as r:
                    foreign = r.status
                return plain, foreign
        finally:
            await runner.cleanup()

    # the socket is the user's alone (0600): what reaches it is the user's own
    assert asyncio.run(main()) == (200, 200)


def test_binding_beyond_loopback_makes_a_token_unless_given(tmp_path: Path) -> None:
    assert Access.for_bind("127.0.0.1", None).token is None
    assert Access.for_bind("localhost", None).token is None
    made = Access.for_bind("0.0.0.0", None)
    again = Access.for_bind("0.0.0.0", None)
    assert made.generated and made.token and len(made.token) >= 16
    assert made.token != again.token
    assert made.panel_url(8080) == f"http://{socket.gethostname()}:8080/#token={made.token}"
    file = tmp_path / "token"
    file.write_text(TOKEN + "\n")
    file.chmod(0o600)
    given = Access.for_bind("192.168.1.20", file)
    assert (given.token, given.generated) == (TOKEN, False)
    assert given.panel_url(8080) == f"http://192.168.1.20:8080/#token={TOKEN}"
    assert Access.for_bind("::1", file).panel_url(80) == f"http://[::1]:80/#token={TOKEN}"
    assert Access.for_bind("127.0.0.1", None).panel_url(8080) == "http://127.0.0.1:8080/"


def test_token_files_must_be_private_and_long(tmp_path: Path) -> None:
    file = tmp_path / "token"
    file.write_text(TOKEN)
    file.chmod(0o644)
    with pytest.raises(ConfigError, match=r"others may read it \(chmod 600 .*token\)"):
        read_token(file)
    file.chmod(0o600)
    assert read_token(file) == TOKEN
    file.write_text("short")
    with pytest.raises(ConfigError, match="at least 16 characters"):
        read_token(file)
    file.write_text("two words but long enough")
    with pytest.raises(ConfigError, match="one word"):
        read_token(file)
    with pytest.raises(ConfigError, match="missing: No such file"):
        read_token(tmp_path / "missing")


@pytest.mark.parametrize(("host", "loopback"), [
    ("127.0.0.1", True), ("127.8.9.1", True), ("::1", True), ("[::1]", True),
    ("localhost", True), ("0.0.0.0", False), ("::", False), ("192.168.1.20", False),
    ("rig.local", False)])
def test_what_counts_as_loopback(host: str, loopback: bool) -> None:
    assert is_loopback(host) is loopback




def test_serve_beyond_loopback_makes_a_token_and_says_it_once(tmp_path: Path) -> None:
    server = Serve(tmp_path, http="0.0.0.0:0", port="sim://open")
    try:
        found = re.search(r"panel http://\S+:(\d+)/#token=(\S+) \(a new token, shown once\)",
                          server.ready)
        assert found, server.ready
        port, token = found.groups()
        assert server.url == f"http://127.0.0.1:{port}"
        assert server.call("status")[0] == 401
        server.headers["Authorization"] = f"Bearer {token}"
        assert server.call("status")[0] == 200
    finally:
        server.close()
    assert "serve terminated" in server.stderr
    assert token not in server.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--http", "0.0.0.0:0", "--token-file", "{file}"],
     r"--token-file .*token: others may read it \(chmod 600 .*token\)"),
    (["--token-file", "{file}"], "--token-file goes with --http"),
])
def test_serve_refuses_a_bad_token_file_before_opening_the_bus(
        tmp_path: Path, args: list[str], message: str) -> None:
    file = tmp_path / "token"
    file.write_text(TOKEN)
    file.chmod(0o644)
    log = tmp_path / "bus.log"
    result = subprocess.run(
        [*SERVE_COMMAND, "--port", f"sim://refused?log={log}", "serve",
         *(a.format(file=file) for a in args)],
        capture_output=True, text=True, timeout=60,
        env={**os.environ, "XDG_RUNTIME_DIR": str(tmp_path)})
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and re.search(message, lines[0]), result.stderr
    assert not log.exists()  # the bus was never opened
