"""What every command shares: the chosen config and port, output, input parsing.

Kept light (click and the standard library): the modules that talk to servos
are imported inside the commands that need them, so ``gimbalctl --help``
starts fast.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, NoReturn

import click

from gimbalctl.cli import startup

if TYPE_CHECKING:
    from gimbalctl.config.rig import GimbalConfig
    from gimbalctl.gimbal import GimbalLike


class Session:
    """The global options of one invocation."""

    def __init__(self, config_path: str | None = None, port: str | None = None,
                 verbose: bool = False) -> None:
        self.config_path = config_path
        self.port = port
        self.verbose = verbose
        self._config: GimbalConfig | None = None

    def config(self) -> GimbalConfig:
        """The config: --config, else $GIMBALCTL_CONFIG, else the built-in simulated rig."""
        if self._config is None:
            from gimbalctl.config.rig import resolve_config

            self._config = resolve_config(self.config_path, self.port)
        return self._config

    def open_gimbal(self) -> GimbalLike:
        """Open the gimbal: every servo must answer before anything can move.

        While a serve holds the port, the gimbal is the serve's, reached over its socket.
        Opening is start-up too: the garbage collector is off meanwhile (``startup``).
        """
        startup.pause()
        try:
            from gimbalctl.serve.locate import find_serve

            config = self.config()
            if running := find_serve(config.bus.port):
                from gimbalctl.serve.remote import RemoteGimbal

                return RemoteGimbal(config, running)
            from gimbalctl.gimbal import Gimbal

            return Gimbal.open(config)
        finally:
            startup.resume()


pass_session = click.make_pass_decorator(Session, ensure=True)


def emit_json(data: Mapping[str, Any] | list[Any], *, line: bool = False) -> None:
    """Print ``data`` as JSON on stdout: indented, or with ``line`` one object on one line
    (a stream of them is JSON lines, for ``--watch``)."""
    import json

    click.echo(json.dumps(data, separators=(",", ":")) if line else json.dumps(data, indent=2))
    sys.stdout.flush()


def fail(message: str, code: int = 2) -> NoReturn:
    """One line on stderr, then exit with ``code``."""
    click.echo(f"gimbalctl: error: {message}", err=True)
    sys.exit(code)


def progress_bar(enabled: bool) -> tuple[Callable[[float], None] | None, Callable[[], None]]:
    """A one-line progress bar on stderr (when ``enabled``) and a function to end it."""
    if not enabled:
        return None, lambda: None
    width = 30

    def show(fraction: float) -> None:
        filled = round(width * fraction)
        click.echo(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * fraction:3.0f}%",
                   err=True, nl=False)

    def done() -> None:
        click.echo("", err=True)

    return show, done
