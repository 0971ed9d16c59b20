"""``gimbalctl serve``: hold the bus and take setpoints from the local API and MAVLink."""

from __future__ import annotations

import os
import sys
from dataclasses import replace

import click

from gimbalctl.cli.session import Session, fail, pass_session


def http_address(text: str) -> tuple[str, int]:
    """HOST:PORT to serve the API and the panel on."""
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise click.BadParameter(f"{text!r} is not HOST:PORT", param_hint="--http")
    return host, int(port)


@click.command()
@click.option("--mavlink", "connection", metavar="CONN",
              help="Speak MAVLink Gimbal Protocol v2 on this pymavlink connection "
                   "(udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, /dev/ttyUSB1,57600). "
                   "Default: the config's [mavlink] connection, if any.")
@click.option("--http", metavar="HOST:PORT",
              help="Serve the API and the browser panel on this TCP address too (127.0.0.1:8080: "
                   "this machine only; 0.0.0.0:8080: the network, with a token).")
@click.option("--token-file", type=click.Path(dir_okay=False), metavar="FILE",
              help="The token every --http API call must carry (a file of mode 0600). Binding "
                   "beyond loopback without one makes up a token and prints it once.")
@click.option("--where", is_flag=True,
              help="Print the path of the port's API socket (for curl --unix-socket) and exit; "
                   "exit 1 if no serve answers there.")
@pass_session
def serve(session: Session, connection: str | None, http: str | None,
          token_file: str | None, where: bool) -> None:
    """Hold the bus and run the control loop until Ctrl-C or SIGTERM.

    \b
    The local API listens on a Unix socket under $XDG_RUNTIME_DIR/gimbalctl/
    (/tmp/gimbalctl-UID/ without it; the user only); while it runs, status, goto,
    jog, home, stop, torque, run and follow go through it.  When ready it prints
    one line: what it serves, where.
    """
    if where:
        from gimbalctl.serve.locate import find_serve, socket_path

        port = session.config().bus.port
        click.echo(socket_path(port))
        sys.exit(0 if find_serve(port) is not None else 1)
    try:
        import aiohttp  # noqa: F401
        import pymavlink  # noqa: F401
    except ImportError as exc:
        fail(f"serve needs {exc.name}: install the serve extra, pip install 'gimbalctl[serve]'")
    address = http_address(http) if http is not None else None
    if token_file is not None and address is None:
        raise click.UsageError("--token-file goes with --http")
    if connection is not None and not connection.strip():
        raise click.BadParameter("must not be empty", param_hint="--mavlink")
    from gimbalctl.serve.security import Access
    from gimbalctl.serve.server import ServeOptions
    from gimbalctl.serve.server import serve as run_serve

    access = None if address is None else Access.for_bind(address[0], token_file)

    config = session.config()
    mavlink = config.mavlink
    if connection is not None:
        mavlink = replace(mavlink, connection=connection)
    code = run_serve(config, ServeOptions(address, mavlink if mavlink.connection else None,
                                          access))
    # The gimbal is stopped and closed, the loop's process ended: the process ends here.
    # Python's teardown would find ruckig's plans still held by the threads ending with it
    # and print them on the terminal as leaks.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


COMMANDS = (serve,)
