"""Where a serve listens: one Unix socket per port under ``$XDG_RUNTIME_DIR/gimbalctl/``.

Standard library only, so every CLI command can look for a running serve
cheaply: socket is imported only when a serve's socket file is there, and the
name's digest is a CRC (hashlib's import alone costs milliseconds).  The
socket's name comes from the port (a ``sim://`` port without its options, which
change how the simulator behaves but not which bus it is); the serve's pid comes
from the kernel (``SO_PEERCRED``), never from a file that could be stale.
"""

from __future__ import annotations

import os
import re
import zlib


def runtime_dir() -> str:
    """``$XDG_RUNTIME_DIR/gimbalctl``, else a per-user directory under /tmp."""
    base = os.environ.get("XDG_RUNTIME_DIR")
    if base:
        return os.path.join(base, "gimbalctl")
    return f"/tmp/gimbalctl-{os.getuid()}"


def bus_name(port: str) -> str:
    """The bus a port string names: a ``sim://`` URL without its options, else the port."""
    return port.split("?", 1)[0] if port.startswith("sim://") else port


def socket_path(port: str) -> str:
    """The serve socket for ``port``: readable, and short enough for AF_UNIX."""
    name = bus_name(port)
    readable = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("_")[:40]
    digest = f"{zlib.crc32(name.encode()):08x}"
    return os.path.join(runtime_dir(), f"{readable}-{digest}.sock")


class RunningServe:
    """A serve that answers on its socket.

    A plain class: typing's NamedTuple would import typing, most of what the lean
    ``status`` through a serve would otherwise import.
    """

    __slots__ = ("path", "pid")

    def __init__(self, path: str, pid: int) -> None:
        self.path = path
        self.pid = pid


def find_serve(port: str) -> RunningServe | None:
    """The serve holding ``port``, if one is running (a socket nobody answers is stale)."""
    path = socket_path(port)
    if not os.path.exists(path):
        return None
    import socket
    import struct

    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        try:
            sock.connect(path)
        except OSError:
            return None
        creds = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    pid, _, _ = struct.unpack("3i", creds)
    return RunningServe(path, pid)
