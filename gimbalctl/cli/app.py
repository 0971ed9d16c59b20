"""The ``gimbalctl`` command: global options, the command list, errors and exit codes.

Exit codes: 0 done; 2 bad input (usage, config, unreachable target, missing
port: nothing was sent to a servo); 3 bus or servo fault; 130 interrupted
(Ctrl-C) and 128 + the signal's number (SIGTERM 143, SIGHUP 129), each after a
controlled stop.  Errors are one line on stderr; ``-v`` adds the
traceback.
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Sequence

import click

from gimbalctl import __version__
from gimbalctl.cli import admin, follow, inspect, moves, servo
from gimbalctl.cli import serve as serve_command
from gimbalctl.cli.analyze import analyze
from gimbalctl.cli.session import Session
from gimbalctl.errors import BusError, GimbalError, MoveTimeoutError, PortError, Terminated

EPILOG = """\b
With no config, gimbalctl drives its built-in simulated gimbal on
sim://default, so every command works on a fresh install.  Angles are in
degrees; see README.md for the frames and signs."""

# Commands that talk to servos one by one: refused while a serve holds the port.
NEEDS_THE_BUS = ("scan", "doctor", "servo", "calibrate")


@click.group(epilog=EPILOG, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--config", "config_path", metavar="FILE", envvar="GIMBALCTL_CONFIG",
              help="Gimbal config (TOML). Default: $GIMBALCTL_CONFIG, else the built-in "
                   "simulated gimbal.")
@click.option("--port", metavar="PORT", envvar="GIMBALCTL_PORT",
              help="Serial port: a device path, socket://HOST:PORT, rfc2217://..., or "
                   "sim://NAME. Overrides the config's bus.port.")
@click.option("-v", "--verbose", is_flag=True, help="Show tracebacks with errors.")
@click.version_option(__version__, prog_name="gimbalctl")
@click.pass_context
def cli(ctx: click.Context, config_path: str | None, port: str | None, verbose: bool) -> None:
    """Control a pan-tilt-roll camera gimbal built from serial-bus servos."""
    for option, value in (("--config", config_path), ("--port", port)):
        if value is not None and not value.strip():
            raise click.BadParameter("must not be empty", param_hint=option)
    ctx.obj = Session(config_path, port, verbose)
    if ctx.invoked_subcommand in NEEDS_THE_BUS:
        from gimbalctl.serve.locate import find_serve

        bus_port = ctx.obj.config().bus.port
        if running := find_serve(bus_port):
            raise PortError(f"{bus_port} is held by gimbalctl serve (pid {running.pid}): "
                            f"{ctx.invoked_subcommand} needs the bus itself; stop the serve "
                            "first")


for command in (*moves.COMMANDS, *follow.COMMANDS, *inspect.COMMANDS, analyze,
                *admin.COMMANDS, *servo.COMMANDS, *serve_command.COMMANDS):
    cli.add_command(command)


def exit_code(exc: BaseException) -> int:
    """The exit code for an error (see the module docstring)."""
    if isinstance(exc, PortError):
        return 2  # nothing was sent: the port itself is the problem
    if isinstance(exc, BusError | MoveTimeoutError):
        return 3
    if isinstance(exc, GimbalError | ValueError | click.UsageError | OSError):
        return 2
    return 1


def _terminate_like_ctrl_c() -> None:
    """SIGTERM and SIGHUP raise Terminated, so a move brakes as on Ctrl-C before exiting."""
    import signal

    def handler(signum: int, frame: object) -> None:
        raise Terminated(signum, signal.Signals(signum).name)

    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), handler)


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line (the ``gimbalctl`` console script)."""
    verbose = "-v" in (argv if argv is not None else sys.argv[1:]) or \
        "--verbose" in (argv if argv is not None else sys.argv[1:])
    _terminate_like_ctrl_c()
    try:
        cli.main(args=list(argv) if argv is not None else None, prog_name="gimbalctl",
                 standalone_mode=False)
    except click.exceptions.Exit as done:
        sys.exit(done.exit_code)
    except (KeyboardInterrupt, click.exceptions.Abort) as stop:
        signal_ = stop if isinstance(stop, Terminated) else stop.__cause__  # (click wraps it)
        if isinstance(signal_, Terminated):
            click.echo(f"gimbalctl: {signal_.name}; the gimbal was stopped", err=True)
            sys.exit(128 + signal_.signum)
        click.echo("gimbalctl: interrupted; the gimbal was stopped", err=True)
        sys.exit(130)
    except click.UsageError as exc:
        hint = f" (try: {exc.ctx.command_path} --help)" if exc.ctx else ""
        click.echo(f"gimbalctl: error: {exc.format_message()}{hint}", err=True)
        sys.exit(2)
    except Exception as exc:  # every error ends as one line and an exit code
        if verbose:
            traceback.print_exc()
        kind = "" if exit_code(exc) != 1 else "internal error: "
        message = str(exc) or type(exc).__name__
        click.echo(f"gimbalctl: error: {kind}{message}", err=True)
        sys.exit(exit_code(exc))
