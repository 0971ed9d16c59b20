"""Who may use serve's API over TCP: loopback by default, a token for any other address.

A browser is the risk here, not only the network: any web page the operator has open
can send requests to ``127.0.0.1``. So, on TCP:

- a loopback bind answers only to loopback names in the ``Host`` header, which defeats
  DNS rebinding (another site's name pointed at 127.0.0.1);
- a request from another origin (``Origin`` or ``Sec-Fetch-Site`` says so) is refused,
  WebSocket handshakes included;
- with a token (required to bind anything but loopback), every ``/api/`` call and the
  WebSocket carry it: ``Authorization: Bearer TOKEN``, or ``?token=TOKEN`` where a browser
  cannot set headers (the WebSocket). The panel's own files need no token: they hold none.

Requests over serve's Unix socket (mode 0600, the user only) pass untouched.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import socket
import stat
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from aiohttp import web
from aiohttp.typedefs import Handler, Middleware

from gimbalctl.errors import ConfigError

MIN_TOKEN_CHARS = 16


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or address) is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def read_token(path: str | Path) -> str:
    """The token in ``path``: the user's alone (mode 0600) and too long to guess."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        token = path.read_text(encoding="utf-8").strip()
    except OSError as exc:
        raise ConfigError(f"--token-file {path}: {exc.strerror or exc}") from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ConfigError(f"--token-file {path}: others may read it (chmod 600 {path})")
    if len(token) < MIN_TOKEN_CHARS or any(c.isspace() for c in token):
        raise ConfigError(f"--token-file {path}: the token must be one word of at least "
                          f"{MIN_TOKEN_CHARS} characters")
    return token


@dataclass(frozen=True)
class Access:
    """The rules for one TCP listener: the address it binds, and the token if one is needed."""

    host: str
    token: str | None
    generated: bool = False  # made up at start: say it once, it is written nowhere

    @classmethod
    def for_bind(cls, host: str, token_file: str | Path | None) -> Access:
        """Loopback needs no token; any other address uses the file's, else a fresh one."""
        if token_file is not None:
            return cls(host, read_token(token_file))
        if is_loopback(host):
            return cls(host, None)
        return cls(host, secrets.token_urlsafe(24), generated=True)

    def panel_url(self, port: int) -> str:
        """Where a browser finds the panel (the token rides in the fragment, never sent)."""
        host = self.host
        if host in ("0.0.0.0", "::", ""):
            host = socket.gethostname()
        elif ":" in host:
            host = f"[{host}]"
        fragment = f"#token={self.token}" if self.token else ""
        return f"http://{host}:{port}/{fragment}"

    def host_allowed(self, header: str) -> bool:
        """Whether a ``Host`` header may reach this listener: on a loopback bind, only a
        loopback name (any port: an SSH tunnel or a relay may forward another one)."""
        if not is_loopback(self.host):
            return True  # reachable by any name: the token guards it
        try:
            hostname = urlsplit(f"//{header}").hostname
        except ValueError:  # no host name at all ("[::1"): not a loopback one
            return False
        return is_loopback(hostname or "")

    def token_given(self, request: web.Request) -> bool:
        """Whether ``request`` carries the token (always true when none is needed)."""
        if self.token is None:
            return True
        scheme, _, value = request.headers.get("Authorization", "").partition(" ")
        given = value if scheme.lower() == "bearer" else request.query.get("token", "")
        # (A header of bytes that are not text compares as wrong, not as an error.)
        return hmac.compare_digest(given.encode(errors="replace"), self.token.encode())

    def refusal(self, request: web.Request) -> web.Response | None:
        """The answer that refuses ``request``, or None to let it through."""
        if _over_unix_socket(request):
            return None
        if not self.host_allowed(request.host):
            return _refuse(421, f"this server answers to loopback names only, not {request.host}")
        if _cross_origin(request):
            return _refuse(403, "requests from other web pages are refused")
        if request.path.startswith("/api/") and not self.token_given(request):
            return _refuse(401, "this server needs its access token: open the panel at "
                                "http://HOST:PORT/#token=TOKEN, or send Authorization: "
                                "Bearer TOKEN")
        return None

    def middleware(self) -> Middleware:
        """An aiohttp middleware that applies these rules to every request."""

        @web.middleware
        async def guard(request: web.Request, handler: Handler) -> web.StreamResponse:
            return self.refusal(request) or await handler(request)

        return guard


def _refuse(status: int, message: str) -> web.Response:
    return web.json_response({"error": message}, status=status)


def _over_unix_socket(request: web.Request) -> bool:
    sock = request.transport.get_extra_info("socket") if request.transport else None
    return sock is not None and sock.family == socket.AF_UNIX


def _cross_origin(request: web.Request) -> bool:
    """Whether a browser says the request comes from a page of another origin."""
    if request.headers.get("Sec-Fetch-Site", "same-origin") not in ("same-origin", "none"):
        return True
    origin = request.headers.get("Origin")
    if origin is None:
        return False
    try:
        parts = urlsplit(origin)
    except ValueError:  # no URL at all ("http://[::1"): not this page's origin
        return True
    return parts.scheme not in ("http", "https") or parts.netloc != request.host


def protect(app: web.Application, access: Access) -> None:
    """Guard every route of ``app``, before any other middleware (call before it starts)."""
    app.middlewares.insert(0, access.middleware())

