"""The serve's life: open the gimbal, listen, say so in one line, run until a signal, brake.

The gimbal is opened and its control loop run in a process of its own
(``loop_process``); this process serves the clients.  Ctrl-C (SIGINT) and SIGTERM both
brake every joint to a standstill before the process ends, with exit code 130 and 0.
If the loop's process dies, the serve ends with exit code 3 (a fault).  The Unix
socket is created with mode 0600 (the user only) in a directory of mode 0700, and
removed on the way out.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import os
import signal
import sys
from collections.abc import Iterator
from dataclasses import dataclass

from aiohttp import web

from gimbalctl.config.rig import GimbalConfig, MavlinkConfig
from gimbalctl.errors import PortError
from gimbalctl.serve.api import PLANNER, make_app
from gimbalctl.serve.locate import check_private, find_serve, socket_path
from gimbalctl.serve.loop_process import LoopProcess
from gimbalctl.serve.security import Access, protect

EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 0}
# Python runs one thread at a time: the threads that carry commands to the loop's process
# and its answers back (and MAVLink's), back from a wait on the pipe, wait for their turn
# as long as this (5 ms by default, half a period at 100 Hz) while the event loop is busy.
SWITCH_INTERVAL_S = 0.001


@dataclass(frozen=True, slots=True)
class ServeOptions:
    """What to serve on besides the Unix socket."""

    http: tuple[str, int] | None = None
    mavlink: MavlinkConfig | None = None
    access: Access | None = None  # who may use ``http`` (default: loopback, else a new token)


@contextlib.contextmanager
def _umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def claim_socket(port: str) -> str:
    """The socket path for ``port``, free to bind: a stale one is removed, a live one refused."""
    path = socket_path(port)
    folder = os.path.dirname(path)
    os.makedirs(folder, mode=0o700, exist_ok=True)
    if os.lstat(folder).st_uid == os.getuid():
        os.chmod(folder, 0o700)  # yours: closed to others, whatever made it
    check_private(folder)
    if running := find_serve(port):
        raise PortError(f"{port} is already served by gimbalctl serve (pid {running.pid})")
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    return path


def serve(config: GimbalConfig, options: ServeOptions) -> int:
    """Serve the gimbal of ``config`` until SIGINT or SIGTERM; the exit code."""
    path = claim_socket(config.bus.port)
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    controller = LoopProcess(config, status_hz=20.0)
    controller.start()
    try:
        code = asyncio.run(_serve(controller, path, options))
    finally:
        controller.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
    if code == LOST:
        print("gimbalctl: serve ended: its control loop's process died (the servos hold "
              "their last goals)", file=sys.stderr, flush=True)
        return code
    how = "interrupted" if code == 130 else "terminated"
    print(f"gimbalctl: serve {how}; the gimbal was stopped", file=sys.stderr, flush=True)
    return code


LOST = 3  # the exit code when the loop's process died: a fault, as the command line's


async def _serve(controller: LoopProcess, path: str, options: ServeOptions) -> int:
    loop = asyncio.get_running_loop()
    stopped: asyncio.Future[int] = loop.create_future()

    def stop(code: int) -> None:
        if not stopped.done():
            stopped.set_result(code)

    for signum, code in EXIT_CODES.items():
        loop.add_signal_handler(signum, stop, code)

    def lost() -> None:
        loop.call_soon_threadsafe(stop, LOST)
    controller.on_lost = lost
    app = make_app(controller)
    app[PLANNER].start()
    access = options.access
    if options.http is not None:
        access = access or Access.for_bind(options.http[0], None)
        protect(app, access)
    runner = web.AppRunner(app, handle_signals=False, shutdown_timeout=1.0)
    await runner.setup()
    endpoint = None
    try:
        with _umask(0o177):
            await web.UnixSite(runner, path).start()
        where = [path]
        if options.http is not None:
            site = web.TCPSite(runner, *options.http)
            await site.start()
            host, port = runner.addresses[-1][:2]
            where.append(f"http://{host}:{port}" if ":" not in host else f"http://[{host}]:{port}")
            if access is not None and access.generated:
                where.append(f"panel {access.panel_url(port)} (a new token, shown once)")
        if options.mavlink is not None:
            from gimbalctl.serve.mavlink import MavlinkEndpoint

            endpoint = MavlinkEndpoint(controller, options.mavlink)
            endpoint.start()
            where.append(endpoint.describe())
        port_name = controller.config.bus.port
        gc.freeze()  # what start-up made is kept: collections need not look at it again
        print(f"serving {port_name} on {', '.join(where)} (pid {os.getpid()}, its control "
              f"loop pid {controller.pid})", flush=True)
        code = await stopped
    finally:
        gc.unfreeze()  # so that what start-up made is let go of as the process ends
        if endpoint is not None:
            endpoint.close()
        await runner.cleanup()
    return code
