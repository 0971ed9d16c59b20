"""``gimbalctl --help`` as click writes it WIDTH columns wide, for the lean path
(``lean``) to print without importing click.  Generated from click's own rendering; a test
fails when the two differ (tests/gimbalctl/test_cli_startup.py, which writes it anew).
"""

WIDTH = 78
TEXT = (
    'Usage: gimbalctl [OPTIONS] COMMAND [ARGS]...\n'
    '\n'
    '  Control a camera gimbal built from serial-bus servos: pan-tilt-roll, or a\n'
    '  pan-tilt head.\n'
    '\n'
    'Options:\n'
    '  --config FILE  Gimbal config (TOML). Default: $GIMBALCTL_CONFIG, else\n'
    '                 $XDG_CONFIG_HOME/gimbalctl/config.toml, else the built-in\n'
    '                 simulated gimbal.\n'
    '  --port PORT    Serial port: a device path, socket://HOST:PORT,\n'
    '                 rfc2217://..., or sim://NAME. Default: $GIMBALCTL_PORT, else\n'
    "                 the config's bus.port.\n"
    '  -v, --verbose  Log retries, timeouts and port details, and show tracebacks,\n'
    '                 on stderr.\n'
    '  --version      Show the version and exit.\n'
    '  -h, --help     Show this message and exit.\n'
    '\n'
    'Commands:\n'
    "  analyze    Show where the mechanism's gimbal lock lies and rank the axis\n"
    '             orders for a region.\n'
    "  calibrate  Find each joint's mechanical zero and limits, and write them to\n"
    '             --output.\n'
    '  config     Check and explain gimbal configs.\n'
    '  doctor     Check the port, the baud rate, the USB latency timer and the\n'
    "             servos' reply delay.\n"
    '  follow     Track setpoints streamed as JSON lines on stdin.\n'
    '  goto       Move the camera to an orientation, joint angles or a point to\n'
    '             look at.\n'
    '  home       Move every joint to zero: the camera looks straight ahead along\n'
    "             the base's x axis.\n"
    '  jog        Turn the camera by DEGREES about pan, tilt or roll (or --axis\n'
    '             X,Y,Z).\n'
    '  plot       Draw a recording (goto, jog or run --record FILE, CSV or JSON\n'
    '             lines) as a PNG.\n'
    '  run        Play a keyframe move from a TOML file (see README: keyframe\n'
    '             files).\n'
    '  scan       Find the servos on the bus: ID, model, firmware and baud rate.\n'
    '  serve      Hold the bus and run the control loop until Ctrl-C or SIGTERM.\n'
    '  servo      Set servos up: IDs, baud rates, registers, reboot, factory reset.\n'
    "  sim        The built-in simulator's saved state (servos keep it between\n"
    '             commands).\n'
    '  stabilise  Hold the camera in the earth frame on a moving base (through a\n'
    '             running serve).\n'
    "  status     Where the camera points, the joints, each servo's health,\n"
    '             distance to gimbal lock.\n'
    '  stop       Brake every joint to a standstill (for a move started with --no-\n'
    '             wait).\n'
    "  torque     Switch the servos' torque on (holding where they are) or off\n"
    '             (limp).\n'
    '\n'
    '  Environment:\n'
    '    GIMBALCTL_CONFIG  the config file when --config is not given\n'
    '    GIMBALCTL_PORT    the port when --port is not given\n'
    '    XDG_CONFIG_HOME   gimbalctl/config.toml there is the config when neither is set\n'
    '  \x08\n'
    '  With no config at all, gimbalctl drives its built-in simulated gimbal on\n'
    '  sim://default, so every command works on a fresh install.  Angles are in\n'
    '  degrees; see README.md for the frames and signs.\n'
    '  \x08\n'
    '  Exit codes: 0 done, 2 bad input (nothing moved), 3 bus or servo fault,\n'
    '  4 not confirmed (nothing written), 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP\n'
    '  (each after a controlled stop), 1 a bug in gimbalctl.\n'
)
