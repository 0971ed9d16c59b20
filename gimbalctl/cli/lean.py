"""``gimbalctl status`` through a running serve, without click or the gimbal's classes.

Through a serve, a status is one request over a Unix socket: the full command line
(click, the config's validation, the gimbal's classes) would cost several times the
request.  So ``main`` tries this path first, for a command line it reads exactly:
``[--config FILE] [--port PORT] status [--json]`` (either option also as
``--option=VALUE``) with a serve holding the chosen port.  It prints what the full
``status`` prints, from the same record.  Anything else (another command or option, no
serve, a config it cannot read the port of, a request that fails) leaves the command
line untouched for the full path, which then says what is wrong.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence

from gimbalctl.config.source import builtin_text, chosen_config_file, chosen_port, read_text
from gimbalctl.errors import GimbalError

_OPTIONS = ("--config", "--port")  # the global options this path reads


def status_through_serve(args: Sequence[str]) -> bool:
    """Print the status of the serve holding the chosen port, if ``args`` is a plain
    ``status`` and a serve is running; False (nothing printed) otherwise."""
    plain = _plain_status(args)
    if plain is None:
        return False
    options, as_json = plain
    port = chosen_port(options.get("--port"), os.environ) or _config_port(
        chosen_config_file(options.get("--config"), os.environ))
    if port is None:
        return False
    from gimbalctl.serve.locate import find_serve

    try:
        running = find_serve(port)
    except GimbalError:  # not your serve: the full path refuses it, in its words
        return False
    if running is None:
        return False
    from gimbalctl.serve.client import ServeClient

    try:
        record = ServeClient(running).request("GET", "/api/status")
    except GimbalError:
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
    import tomllib

    try:
        port = tomllib.loads(builtin_text() if path is None else read_text(path))["bus"]["port"]
    except (GimbalError, ValueError, KeyError, TypeError):  # (TOMLDecodeError: ValueError)
        return None
    return port if isinstance(port, str) else None
