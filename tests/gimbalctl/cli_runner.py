"""Running ``gimbalctl`` from the tests: in this process (``cli``), or as a process of its own
(``spawn``, ``command``) where the process is itself what is tested.

A process costs about half a second of start-up; ``cli`` calls ``gimbalctl.cli.main`` with
the arguments instead, its stdout and stderr captured and its stdin given, and then puts
back everything a run of the command line can change in the process, so the next call (or
test) starts as a new process would: the signal handlers, the root and ``gimbalctl``
loggers, ``os.environ``, ``sys.stdin``, the garbage collector and ``gimbalctl.cli.startup``'s
state.  A call that leaves a simulated port open, or the collector off, fails the test.

A real process stays where it matters: signals sent to a running command (Ctrl-C,
SIGTERM), a pty as the terminal, which modules a fresh interpreter imports, the console
script and ``python -m gimbalctl`` themselves, start-up hooks (``sitecustomize`` on
PYTHONPATH), and commands that run beside another process holding the port.
"""

from __future__ import annotations

import contextlib
import gc
import io
import logging
import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TextIO, cast

import pytest

SCRIPT = str(Path(sys.executable).parent / "gimbalctl")  # the console script

# Every signal a command could take over (it sets SIGTERM and SIGHUP; Python's own SIGINT
# handler and SIGPIPE's "ignore" must survive it), and those pytest and its plugins use.
_SIGNALS = tuple(getattr(signal, name) for name in (
    "SIGINT", "SIGTERM", "SIGHUP", "SIGPIPE", "SIGQUIT", "SIGALRM", "SIGUSR1", "SIGUSR2",
    "SIGCHLD") if hasattr(signal, name))
_LOGGERS = ("", "gimbalctl")  # the root logger, and the one ``-v`` sets up

Environment = Mapping[str, str | None]  # a name set to None is removed for the call


class Lines(Protocol):
    """What a command reads its input through (a stream, or a stand-in for one)."""

    def readline(self) -> str: ...

    def isatty(self) -> bool: ...


Input = str | Lines | None  # a command's stdin: the text itself, a stream, or none


class Outcome(Protocol):
    """What a run left: ``Result`` (in this process) or ``subprocess.CompletedProcess``."""

    @property
    def returncode(self) -> int: ...

    @property
    def stdout(self) -> str: ...

    @property
    def stderr(self) -> str: ...


@dataclass(frozen=True)
class Result:
    """One in-process run of the command line: as ``subprocess.CompletedProcess[str]``."""

    args: tuple[str, ...]
    returncode: int
    stdout: str
    stderr: str


Runner = Callable[..., Outcome]


def cli(*args: str, check: bool = False, env: Environment | None = None,
        stdin: Input = None) -> Result:
    """``gimbalctl ARGS`` in this process; with ``check``, fail the test on a non-zero exit.

    ``env`` is applied over ``os.environ`` for this call only; ``stdin`` is the text (or a
    stream) the command reads, by default none: the end of input at once.
    """
    from gimbalctl.cli import main

    out, err = io.StringIO(), io.StringIO()
    stream = io.StringIO(stdin or "") if stdin is None or isinstance(stdin, str) else stdin
    with (_process_state_restored(args, env, stream), contextlib.redirect_stdout(out),
          contextlib.redirect_stderr(err)):
        try:
            main(list(args))
            code = 0
        except SystemExit as done:
            code = _exit_status(done.code, err)
    result = Result(args, code, out.getvalue(), err.getvalue())
    if check and code != 0:
        pytest.fail(f"gimbalctl {' '.join(args)} exited {code}: {result.stderr}")
    return result


def _exit_status(code: object, err: io.StringIO) -> int:
    """The exit status ``sys.exit(code)`` gives a process."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    err.write(f"{code}\n")  # as the interpreter does for sys.exit("message")
    return 1


@contextlib.contextmanager
def _process_state_restored(args: tuple[str, ...], env: Environment | None,
                            stdin: Lines) -> Iterator[None]:
    """Around one call: apply ``env`` and ``stdin``, then put back what the call changed."""
    from gimbalctl.cli import startup

    handlers = {signum: signal.getsignal(signum) for signum in _SIGNALS}
    loggers = {name: _logger_state(logging.getLogger(name)) for name in _LOGGERS}
    logging_disabled = logging.root.manager.disable
    environ = dict(os.environ)
    saved_stdin = sys.stdin
    collecting = gc.isenabled()
    program, paused = startup._program, startup._paused
    ports = set(_open_sim_ports())
    for name, value in (env or {}).items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    sys.stdin = cast(TextIO, stdin)
    try:
        yield
    finally:
        sys.stdin = saved_stdin
        _restore_environ(environ)
        for logger_name, state in loggers.items():
            _restore_logger(logging.getLogger(logger_name), state)
        logging.disable(logging_disabled)
        for signum, handler in handlers.items():
            if handler is not None and signal.getsignal(signum) is not handler:
                signal.signal(signum, handler)
        startup._program, startup._paused = program, paused
        collector_left_off = collecting and not gc.isenabled()
        if collecting:
            gc.enable()
    what = f"gimbalctl {' '.join(args)}"
    if left_open := sorted(set(_open_sim_ports()) - ports):
        pytest.fail(f"{what} left sim ports open: {left_open}")
    if collector_left_off:
        pytest.fail(f"{what} left the garbage collector off")


def _open_sim_ports() -> list[str]:
    state = sys.modules.get("firmware_sim.state")
    return list(state.open_names()) if state is not None else []


_LoggerState = tuple[list[logging.Handler], int, bool, bool]


def _logger_state(logger: logging.Logger) -> _LoggerState:
    return list(logger.handlers), logger.level, logger.propagate, logger.disabled


def _restore_logger(logger: logging.Logger, state: _LoggerState) -> None:
    handlers, level, propagate, disabled = state
    for handler in logger.handlers:
        if handler not in handlers:
            handler.close()
    logger.handlers[:] = handlers
    logger.setLevel(level)
    logger.propagate, logger.disabled = propagate, disabled


def _restore_environ(saved: dict[str, str]) -> None:
    for name in set(os.environ) - set(saved):
        del os.environ[name]
    for name, value in saved.items():
        if os.environ.get(name) != value:
            os.environ[name] = value


def ok(*args: str, env: Environment | None = None, stdin: Input = None) -> str:
    """``gimbalctl ARGS`` in this process, which must succeed: what it printed on stdout."""
    return cli(*args, check=True, env=env, stdin=stdin).stdout


def refused(*args: str, words: str, code: int = 2, env: Environment | None = None,
            runner: Runner = cli) -> str:
    """The command fails with ``code`` and one line on stderr naming ``words``, with no
    traceback; that line.  ``runner``: ``cli`` (in this process) or ``spawn``."""
    done = runner(*args, env=env)
    assert done.returncode == code, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("gimbalctl: error: ") and words in lines[0], lines[0]
    assert "Traceback" not in done.stderr
    return lines[0]


def command(*args: str, script: bool = False) -> list[str]:
    """The argv of a gimbalctl process: ``python -m gimbalctl ARGS``, or with ``script``
    the console script."""
    return [SCRIPT, *args] if script else [sys.executable, "-m", "gimbalctl", *args]


def environment(env: Environment | None) -> dict[str, str]:
    """``os.environ`` with ``env`` applied (a name set to None removed)."""
    merged = dict(os.environ)
    for name, value in (env or {}).items():
        if value is None:
            merged.pop(name, None)
        else:
            merged[name] = value
    return merged


def spawn(*args: str, check: bool = False, env: Environment | None = None,
          stdin: str | None = None, timeout: float = 60, script: bool = False,
          cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``gimbalctl ARGS`` as a process of its own (see ``command``); with ``check``, fail
    the test on a non-zero exit."""
    done = subprocess.run(command(*args, script=script), capture_output=True, text=True,
                          input=stdin, timeout=timeout, check=False, env=environment(env),
                          cwd=cwd)
    if check and done.returncode != 0:
        pytest.fail(f"gimbalctl {' '.join(args)} exited {done.returncode}: {done.stderr}")
    return done
