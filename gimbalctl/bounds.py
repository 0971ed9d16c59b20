"""How big a number a user may type or write for each kind of value.

Beyond these a value is a typo, not a move: refused where it is read (the command line,
keyframe files) with the option or key named, rather than turned into nonsense later.
Standard library only; the CLI imports this on every start.
"""

MAX_ANGLE_DEG = 3600.0
"""Ten turns: more than any joint or jog needs, small enough that no angle loses its degrees."""
MAX_COORDINATE = 1e6
"""Quaternion components, axis vectors and look-at points (metres): no further than this."""
MAX_SPEED_DPS = 3600.0
MAX_DURATION_S = 86400.0
MAX_BAUD = 20_000_000
MAX_LOOPS = 10_000
"""Passes of a keyframe run."""
