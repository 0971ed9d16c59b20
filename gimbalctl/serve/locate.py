"""Where a serve listens: one Unix socket per port under ``$XDG_RUNTIME_DIR/gimbalctl/``.

Standard library only, so every CLI command can look for a running serve
cheaply: socket is imported only when a serve's socket file is there, and the
name's digest is a CRC (hashlib's import alone costs milliseconds).  The
socket's name comes from the port (a ``sim://`` port without its options, which
change how the simulator behaves but not which bus it is); the serve's pid comes
from the kernel (``SO_PEERCRED``), never from a file that could be stale.

Only your own serve is talked to: the directory must be yours and closed to everyone
else (mode 0700), and the process answering on the socket must run as you.  Otherwise
another user could put a socket where the CLI looks (``/tmp/gimbalctl-UID`` is anyone's
to create first) and answer for your gimbal: that is refused, in one line naming why.
"""

from __future__ import annotations

import os
import re
import stat
import zlib

from gimbalctl.errors import PortError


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


def check_private(folder: str) -> None:
    """PortError unless ``folder`` is a directory of yours that no one else may enter."""
    info = os.lstat(folder)
    advice = "remove it, or set XDG_RUNTIME_DIR to a directory of your own"
    if not stat.S_ISDIR(info.st_mode):
        raise PortError(f"{folder} is not a directory: not a place for serve sockets ({advice})")
    if info.st_uid != os.getuid():
        raise PortError(f"{folder} belongs to uid {info.st_uid}, not to you: its serve "
                        f"sockets are not yours to trust ({advice})")
    if info.st_mode & 0o077:
        raise PortError(f"{folder} is open to others (mode {info.st_mode & 0o777:04o}, not "
                        f"0700): a serve socket there could be anyone's ({advice})")


def find_serve(port: str) -> RunningServe | None:
    """The serve holding ``port``, if one is running (a socket nobody answers is stale);
    PortError if the socket's directory or the process answering on it is not yours."""
    path = socket_path(port)
    if not os.path.exists(path):
        return None
    check_private(os.path.dirname(path))
    import socket
    import struct

    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as sock:
        try:
            sock.connect(path)
        except OSError:
            return None
        creds = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    pid, uid, _ = struct.unpack("3i", creds)
    if uid != os.getuid():
        raise PortError(f"{path} is answered by uid {uid} (pid {pid}), not by you: not your "
                        "serve, so nothing is sent to it")
    return RunningServe(path, pid)
