"""A click group whose commands are imported only when one of them is used.

``gimbalctl --help`` lists every command from a table of one-line summaries, so
it imports none of the command modules (nor what they import); ``gimbalctl
CMD ...`` imports only CMD's module.  A test holds the table to the commands'
own help, so the two cannot drift apart.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

import click


class LazyGroup(click.Group):
    """A group of commands found through ``lazy``: {name: (module, summary)}.

    Each module holds its commands in a ``COMMANDS`` tuple; ``summary`` is the
    first paragraph of the command's help, shortened for the list as click
    shortens it.
    """

    def __init__(self, *args: Any, lazy: Mapping[str, tuple[str, str]], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.lazy = dict(lazy)

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(self.lazy)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in self.lazy:
            return None
        module = importlib.import_module(self.lazy[cmd_name][0])
        command: click.Command = next(c for c in module.COMMANDS if c.name == cmd_name)
        return command

    def resolve_command(self, ctx: click.Context,
                        args: list[str]) -> tuple[str | None, click.Command | None, list[str]]:
        """click's, with "Did you mean" drawn from every command, loaded or not."""
        try:
            return super().resolve_command(ctx, args)
        except click.exceptions.NoSuchCommand as unknown:
            raise click.exceptions.NoSuchCommand(unknown.command_name, possibilities=self.lazy,
                                                 ctx=ctx) from None

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The command list, from the summaries alone: each whole, wrapped as click wraps a
        definition list (a summary cut short mid-sentence says less than one that wraps)."""
        rows = [(name, self.lazy[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)
