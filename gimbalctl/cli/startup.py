"""Start-up without the cyclic garbage collector, when gimbalctl is the program.

A command starts by importing some hundred modules and opening its gimbal: tens of
thousands of objects, nearly all of which live until the process ends.  The cyclic
collector would go through them a dozen times on the way, and once more at exit, to free
nothing: about a tenth of a one-shot ``status``.  So while the command line starts it is
off (from ``main`` until the command begins, and again while the command opens its
gimbal), and what start-up made is then frozen (``gc.freeze``: no later collection looks
at it, and none could free it).  Whatever the command itself does runs with the
collector on, as usual.

Only when gimbalctl is the program (``main()`` with no arguments: the console script and
``python -m gimbalctl``); a program that calls ``main(argv)`` keeps its collector as it is.
"""

from __future__ import annotations

import gc

_program = False  # gimbalctl is the program: start-up may turn the collector off
_paused = False  # start-up turned it off


def begin(program: bool) -> None:
    """The command line starts; ``program``: as the program itself (see above)."""
    global _program
    _program = program
    pause()


def pause() -> None:
    """Turn the collector off for a stretch of start-up (when gimbalctl is the program and
    it is on)."""
    global _paused
    if _program and gc.isenabled():
        gc.disable()
        _paused = True


def resume() -> None:
    """The stretch is over: freeze what it made and turn the collector back on (if
    ``pause`` turned it off)."""
    global _paused
    if _paused:
        _paused = False
        gc.freeze()
        gc.enable()
