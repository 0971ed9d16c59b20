"""The ``gimbalctl`` command: global options, the command list, errors and exit codes.

Exit codes are in ``exit_codes``; SIGTERM and SIGHUP brake as Ctrl-C does and exit
128 + the signal's number (143, 129).  Errors are one line on stderr; ``-v`` adds the
traceback and the log (retries, timeouts, the port and config chosen).  An exception
that is none of the project's own errors is a bug: exit 1, with a line asking for a
report.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import click

from gimbalctl.cli import startup
from gimbalctl.cli.exit_codes import BAD_INPUT, BUG, DONE, FAULT, INTERRUPTED
from gimbalctl.cli.lazy import LazyGroup
from gimbalctl.cli.lean import help_width
from gimbalctl.errors import BusError, GimbalError, MoveTimeoutError, PortError, Terminated

# Every command: the module that holds it (in its COMMANDS) and the first paragraph of its
# help, which ``gimbalctl --help`` lists without importing any command module.
COMMAND_LIST = {
    "analyze": ("analyze", "Show where the mechanism's gimbal lock lies and rank the axis "
                           "orders for a region."),
    "calibrate": ("admin", "Find each joint's mechanical zero and limits, and write them to "
                           "--output."),
    "config": ("admin", "Check and explain gimbal configs."),
    "doctor": ("inspect", "Check the port, the baud rate, the USB latency timer and the "
                          "servos' reply delay."),
    "follow": ("follow", "Track setpoints streamed as JSON lines on stdin."),
    "goto": ("moves", "Move the camera to an orientation, joint angles or a point to look at."),
    "home": ("moves", "Move every joint to zero: the camera looks straight ahead along the "
                      "base's x axis."),
    "jog": ("moves", "Turn the camera by DEGREES about pan, tilt or roll (or --axis X,Y,Z)."),
    "plot": ("plot", "Draw a recording (goto, jog or run --record FILE, CSV or JSON lines) as "
                     "a PNG."),
    "run": ("moves", "Play a keyframe move from a TOML file (see README: keyframe files)."),
    "scan": ("inspect", "Find the servos on the bus: ID, model, firmware and baud rate."),
    "serve": ("serve", "Hold the bus and run the control loop until Ctrl-C or SIGTERM."),
    "servo": ("servo", "Set servos up: IDs, baud rates, registers, reboot, factory reset."),
    "sim": ("admin", "The built-in simulator's saved state (servos keep it between commands)."),
    "stabilise": ("moves", "Hold the camera in the earth frame on a moving base (through a "
                           "running serve)."),
    "status": ("inspect", "Where the camera points, the joints, each servo's health, distance "
                          "to gimbal lock."),
    "stop": ("moves", "Brake every joint to a standstill (for a move started with --no-wait)."),
    "torque": ("moves", "Switch the servos' torque on (holding where they are) or off (limp)."),
}

EPILOG = """\b
Environment:
  GIMBALCTL_CONFIG  the config file when --config is not given
  GIMBALCTL_PORT    the port when --port is not given
  XDG_CONFIG_HOME   gimbalctl/config.toml there is the config when neither is set
\b
With no config at all, gimbalctl drives its built-in simulated gimbal on
sim://default, so every command works on a fresh install.  Angles are in
degrees; see README.md for the frames and signs.
\b
Exit codes: 0 done, 2 bad input (nothing moved), 3 bus or servo fault,
4 not confirmed (nothing written), 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP
(each after a controlled stop), 1 a bug in gimbalctl."""

# Commands that talk to servos one by one: refused while a serve holds the port.
NEEDS_THE_BUS = ("scan", "doctor", "servo", "calibrate")
# Commands that only look: a signal ends them with nothing to stop.
LOOK_ONLY = ("analyze", "config", "doctor", "plot", "scan", "sim", "status")
_VALUED = ("--config", "--port")  # the group's options that take a value


def command_of(args: Sequence[str]) -> str | None:
    """The command word of a command line (None when there is none)."""
    words = iter(args)
    for word in words:
        if word in _VALUED:
            next(words, None)
        elif not word.startswith("-"):
            return word
    return None


@click.group(cls=LazyGroup, epilog=EPILOG,
             lazy={name: (f"gimbalctl.cli.{module}", summary)
                   for name, (module, summary) in COMMAND_LIST.items()},
             context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--config", "config_path", metavar="FILE", envvar="GIMBALCTL_CONFIG",
              help="Gimbal config (TOML). Default: $GIMBALCTL_CONFIG, else "
                   "$XDG_CONFIG_HOME/gimbalctl/config.toml, else the built-in simulated "
                   "gimbal.")
@click.option("--port", metavar="PORT", envvar="GIMBALCTL_PORT",
              help="Serial port: a device path, socket://HOST:PORT, rfc2217://..., or "
                   "sim://NAME. Default: $GIMBALCTL_PORT, else the config's bus.port.")
@click.option("-v", "--verbose", is_flag=True,
              help="Log retries, timeouts and port details, and show tracebacks, on stderr.")
@click.version_option(package_name="gimbalctl", prog_name="gimbalctl")
@click.pass_context
def cli(ctx: click.Context, config_path: str | None, port: str | None, verbose: bool) -> None:
    """Control a camera gimbal built from serial-bus servos: pan-tilt-roll, or a
    pan-tilt head."""
    startup.resume()  # the command begins
    for option, value in (("--config", config_path), ("--port", port)):
        if value is not None and not value.strip():
            raise click.BadParameter("must not be empty", param_hint=option)
    _terminate_like_ctrl_c()  # here, before any command: --help needs no signal module
    from gimbalctl.cli.session import Session

    ctx.obj = Session(config_path, port, verbose)
    if ctx.invoked_subcommand in NEEDS_THE_BUS:
        from gimbalctl.serve.locate import find_serve

        bus_port = ctx.obj.config().bus.port
        if running := find_serve(bus_port):
            raise PortError(f"{bus_port} is held by gimbalctl serve (pid {running.pid}): "
                            f"{ctx.invoked_subcommand} needs the bus itself; stop the serve "
                            "first")


def exit_code(exc: BaseException) -> int:
    """The exit code for an error (see ``exit_codes``)."""
    if isinstance(exc, PortError):
        return BAD_INPUT  # nothing was sent: the port itself is the problem
    if isinstance(exc, BusError | MoveTimeoutError):
        return FAULT
    if isinstance(exc, GimbalError | ValueError | click.UsageError | OSError):
        return BAD_INPUT
    return BUG


def _log_to_stderr(args: Sequence[str]) -> None:
    """Show gimbalctl's own log (every layer's module logger) on stderr, from ``args`` on."""
    import logging

    from gimbalctl import debuglog

    debuglog.to_stderr(logging.DEBUG)
    logging.getLogger(__name__).debug("gimbalctl %s", " ".join(args))


def one_line(text: str) -> str:
    """``text`` on one line: click words some messages over several."""
    return " ".join(text.split())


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
    args = list(argv) if argv is not None else sys.argv[1:]
    verbose = "-v" in args or "--verbose" in args
    if verbose:
        _log_to_stderr(args)
    try:
        cli.main(args=args, prog_name="gimbalctl", standalone_mode=False,
                 terminal_width=help_width())
    except click.exceptions.Exit as done:
        sys.exit(done.exit_code)
    except (KeyboardInterrupt, click.exceptions.Abort) as stop:
        signal_ = stop if isinstance(stop, Terminated) else stop.__cause__  # (click wraps it)
        stopped = "" if command_of(args) in LOOK_ONLY else "; the gimbal was stopped"
        if isinstance(signal_, Terminated):
            click.echo(f"gimbalctl: {signal_.name}{stopped}", err=True)
            sys.exit(128 + signal_.signum)
        click.echo(f"gimbalctl: interrupted{stopped}", err=True)
        sys.exit(INTERRUPTED)
    except click.exceptions.NoArgsIsHelpError as exc:
        click.echo(exc.ctx.get_help() if exc.ctx else "usage: gimbalctl COMMAND ...")
        sys.exit(DONE)
    except click.UsageError as exc:
        hint = f" (try: {exc.ctx.command_path} --help)" if exc.ctx else ""
        click.echo(f"gimbalctl: error: {one_line(exc.format_message())}{hint}", err=True)
        sys.exit(BAD_INPUT)
    except Exception as exc:  # every error ends as one line and an exit code
        if verbose:
            import traceback

            traceback.print_exc()
        code = exit_code(exc)
        message = one_line(str(exc)) or type(exc).__name__
        if code == BUG:
            message = (f"internal error: {type(exc).__name__}: {message} (a bug in "
                       "gimbalctl: please report it with the output of the same command "
                       "run with -v)")
        click.echo(f"gimbalctl: error: {message}", err=True)
        sys.exit(code)
