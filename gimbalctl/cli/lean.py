"""The command lines answered without click: the top-level help, and a plain ``status``.

Importing click costs more than printing the help, and click with the command table
about as much as a one-shot status itself.  So ``main`` hands every command line to
``answered`` first, which takes two kinds it reads exactly:

- ``gimbalctl``, ``gimbalctl --help`` or ``-h``: the help as click writes it, stored in
  ``help_text`` (a test holds the two to each other), when click would make it as wide
  (``help_width``); at another width click writes it.
- ``[--config FILE] [--port PORT] status [--json]`` (either option also as
  ``--option=VALUE``): with a serve holding the chosen port the status is one request
  over its Unix socket (no config validation, no gimbal classes); else the gimbal is
  opened here and read.  It prints what the full ``status`` prints, from the same
  record.

Anything else (another command or option, a config or a bus that fails, a request that
fails) leaves the command line untouched for the full path, which then says what is
wrong, with its exit code.
"""

from __future__ import annotations

import os
import sys

from gimbalctl.errors import GimbalError

TYPE_CHECKING = False  # (typing's own costs an import on every start; mypy reads this one)

if TYPE_CHECKING:
    from collections.abc import Sequence
    from typing import Any

    from gimbalctl.serve.locate import RunningServe

_OPTIONS = ("--config", "--port")  # the global options this path reads
_HELP: tuple[list[str], ...] = ([], ["--help"], ["-h"])  # the top-level help's command lines


def answered(args: Sequence[str]) -> bool:
    """Answer ``args`` here when they are the top-level help or a plain status; False
    (nothing printed) otherwise."""
    return _top_help(args) or plain_status(args)


def help_width(max_width: int = 80) -> int:
    """The width click gives help text: the terminal's columns (COLUMNS, else the terminal
    on stdout, else 80, as ``shutil.get_terminal_size`` finds them) less 2, within 50 and
    ``max_width`` - 2.

    Worked out here and handed to click, which would otherwise import shutil for it, and
    shutil imports bz2, lzma and zlib: a sixth of what ``--help`` adds to importing click.
    """
    try:
        columns = int(os.environ.get("COLUMNS", ""))
    except ValueError:
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns  # type: ignore[union-attr]
        except (AttributeError, ValueError, OSError):
            columns = 0
    return max(min(columns or 80, max_width) - 2, 50)


def _top_help(args: Sequence[str]) -> bool:
    """Print the top-level help, if ``args`` ask for it and click would write it as wide
    as the stored text; False (nothing printed) otherwise."""
    if list(args) not in _HELP:
        return False
    from gimbalctl.cli import help_text

    if help_width() != help_text.WIDTH:
        return False
    sys.stdout.write(help_text.TEXT)
    sys.stdout.flush()
    return True


def plain_status(args: Sequence[str]) -> bool:
    """Print the status, if ``args`` is a plain ``status``: the serve's holding the chosen
    port, else the gimbal's, opened here; False (nothing printed) otherwise."""
    plain = _plain_status(args)
    if plain is None:
        return False
    options, as_json = plain
    from gimbalctl.config.source import chosen_config_file, chosen_port

    port = chosen_port(options.get("--port"), os.environ) or _config_port(
        chosen_config_file(options.get("--config"), os.environ))
    if port is None:
        return False
    from gimbalctl.serve.locate import find_serve

    try:
        running = find_serve(port)
    except GimbalError:  # not your serve: the full path refuses it, in its words
        return False
    record = _one_shot(options) if running is None else _served(running)
    if record is None:
        return False
    if as_json:
        import json

        text = json.dumps(record, indent=2)
    else:
        from gimbalctl.cli.status_view import status_lines

        text = "\n".join(status_lines(record))
    sys.stdout.write(text + "\n")
    sys.stdout.flush()
    return True


def _served(running: RunningServe) -> dict[str, Any] | None:
    """The status record of the serve ``running``; None when the request fails."""
    from gimbalctl.serve.client import ServeClient

    try:
        record: dict[str, Any] = ServeClient(running).request("GET", "/api/status")
    except GimbalError:
        return None
    return record


def _one_shot(options: dict[str, str]) -> dict[str, Any] | None:
    """The status record of the gimbal, opened and read here (the garbage collector off
    meanwhile, as for any start-up); None when the config or the bus fails."""
    from gimbalctl.cli import startup
    from gimbalctl.config.rig import resolve_config
    from gimbalctl.gimbal import Gimbal
    from gimbalctl.records import status_record

    startup.pause()
    try:
        with Gimbal.open(resolve_config(options.get("--config"), options.get("--port"))) as g:
            return status_record(g.status())
    except (GimbalError, OSError, ValueError):
        return None
    finally:
        startup.resume()


def _plain_status(args: Sequence[str]) -> tuple[dict[str, str], bool] | None:
    """The global options and ``--json`` of a plain ``status`` command line, else None."""
    options: dict[str, str] = {}
    words = iter(args)
    for word in words:
        if word == "status":
            rest = list(words)
            return (options, rest == ["--json"]) if rest in ([], ["--json"]) else None
        name, equals, value = word.partition("=")
        if name not in _OPTIONS:
            return None
        if not equals:
            value = next(words, "")
        if not value.strip():
            return None  # the full path says what is wrong with it
        options[name] = value
    return None


def _config_port(path: str | None) -> str | None:
    """bus.port of the config file at ``path`` (None: the built-in one), read without
    validating the rest; None when it cannot be read."""
    from gimbalctl.config.builtin_data import builtin_data
    from gimbalctl.config.source import read_text

    try:
        if path is None:
            data: dict[str, Any] = builtin_data()
        else:
            import tomllib

            data = tomllib.loads(read_text(path))
        port = data["bus"]["port"]
    except (GimbalError, ValueError, KeyError, TypeError):  # (TOMLDecodeError: ValueError)
        return None
    return port if isinstance(port, str) else None
