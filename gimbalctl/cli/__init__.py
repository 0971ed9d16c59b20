"""The ``gimbalctl`` command line (see ``gimbalctl --help``).

``main`` is the console script.  The top-level help and a plain ``status`` take the lean
path (``lean``: no click); otherwise it imports the commands itself, inside the guard
that turns Ctrl-C into exit 130, so an interrupt during start-up is as quiet as one
during a move, and with the garbage collector off until the command begins (``startup``).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

TYPE_CHECKING = False  # (typing's own costs an import on every start; mypy reads this one)

if TYPE_CHECKING:
    from typing import Any

    from gimbalctl.cli.app import cli

__all__ = ["cli", "main"]


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line; Ctrl-C before the commands are loaded also exits 130."""
    from gimbalctl.cli import startup

    startup.begin(program=argv is None)
    try:
        from gimbalctl.cli.lean import answered

        if answered(sys.argv[1:] if argv is None else argv):
            return
        from gimbalctl.cli.app import main as run

        run(argv)
    except KeyboardInterrupt:  # run handles its own; this is before or after it
        sys.stderr.write("gimbalctl: interrupted\n")
        sys.exit(130)
    finally:
        startup.resume()  # when no command began (help, a usage error)


def __getattr__(name: str) -> Any:
    """``cli``, the click group, loaded when asked for."""
    if name == "cli":
        from gimbalctl.cli.app import cli

        return cli
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
