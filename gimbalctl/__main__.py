"""``python -m gimbalctl``: the same as the ``gimbalctl`` command."""

from gimbalctl.cli import main

main()
