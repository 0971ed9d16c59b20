"""``gimbalctl serve``: hold the bus and take setpoints from the local API and MAVLink."""

from __future__ import annotations

import ipaddress
import sys
from dataclasses import replace

import click

from gimbalctl.cli.session import Session, fail, pass_session


def loopback_address(text: str) -> tuple[str, int]:
    """HOST:PORT on the loopback interface (127.0.0.0/8, ::1 or localhost)."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise click.BadParameter(f"{text!r} is not HOST:PORT", param_hint="--http")
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    if not loopback:
        raise click.BadParameter(f"serves loopback only (127.0.0.1, ::1 or localhost), "
                                 f"not {host}", param_hint="--http")
    return host, int(port)


@click.command()
@click.option("--mavlink", "connection", metavar="CONN",
              help="Speak MAVLink Gimbal Protocol v2 on this pymavlink connection "
                   "(udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, /dev/ttyUSB1,57600). "
                   "Default: the config's [mavlink] connection, if any.")
@click.option("--http", metavar="HOST:PORT",
              help="Serve the API and the browser panel on this loopback TCP address too.")
@pass_session
def serve(session: Session, connection: str | None, http: str | None) -> None:
    """Hold the bus and run the control loop until Ctrl-C or SIGTERM.

    \b
    The local API listens on a Unix socket under $XDG_RUNTIME_DIR/gimbalctl/
    (the user only); while it runs, status, goto, jog, home, stop, torque and
    run go through it.  When ready it prints one line: what it serves, where.
    """
    try:
        import aiohttp  # noqa: F401
        import pymavlink  # noqa: F401
    except ImportError as exc:
        fail(f"serve needs {exc.name}: install the serve extra, pip install 'gimbalctl[serve]'")
    address = loopback_address(http) if http is not None else None
    if connection is not None and not connection.strip():
        raise click.BadParameter("must not be empty", param_hint="--mavlink")
    from gimbalctl.serve.server import ServeOptions
    from gimbalctl.serve.server import serve as run_serve

    config = session.config()
    mavlink = config.mavlink
    if connection is not None:
        mavlink = replace(mavlink, connection=connection)
    sys.exit(run_serve(config, ServeOptions(address, mavlink if mavlink.connection else None)))


COMMANDS = (serve,)
