"""The ``gimbalctl`` command line (see ``gimbalctl --help``)."""

from gimbalctl.cli.app import cli, main

__all__ = ["cli", "main"]
