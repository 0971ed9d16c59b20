"""The command line's exit codes, as the README's table gives them.

0 done; 1 a bug in gimbalctl (the message asks for a report); 2 bad input: usage, config,
unreachable target, missing port (nothing was sent to a servo); 3 bus or servo fault; 4 a
servo command declined or left unanswered (nothing was written); 130 Ctrl-C, after a
controlled stop.
"""

DONE = 0
BUG = 1
BAD_INPUT = 2
FAULT = 3
DECLINED = 4
INTERRUPTED = 130
