"""builtin.toml as tomllib reads it, so that the built-in config needs no
TOML parser at start-up (``config.rig.default_config``, ``cli.lean``).  Generated; a test
fails when the two differ (tests/gimbalctl/test_cli_startup.py, which writes it anew).
"""


def builtin_data() -> dict[str, object]:
    """builtin.toml's tables, made anew for each call."""
    return {'name': 'pan-tilt-roll, simulated XM430-W350',
            'bus': {'protocol': 'dynamixel2',
                    'port': 'sim://default',
                    'baudrate': 1000000,
                    'timeout_ms': 50,
                    'retries': 2},
            'axes': [{'name': 'pan',
                      'axis': 'z',
                      'servo': {'id': 1, 'model': 'XM430-W350'},
                      'min_deg': -180.0,
                      'max_deg': 180.0,
                      'zero_ticks': 2048,
                      'direction': 1,
                      'max_speed_dps': 180.0,
                      'max_accel_dps2': 720.0},
                     {'name': 'tilt',
                      'axis': 'y',
                      'servo': {'id': 2, 'model': 'XM430-W350'},
                      'min_deg': -120.0,
                      'max_deg': 120.0,
                      'zero_ticks': 2048,
                      'direction': 1,
                      'max_speed_dps': 180.0,
                      'max_accel_dps2': 720.0},
                     {'name': 'roll',
                      'axis': 'x',
                      'servo': {'id': 3, 'model': 'XM430-W350'},
                      'min_deg': -90.0,
                      'max_deg': 90.0,
                      'zero_ticks': 2048,
                      'direction': 1,
                      'max_speed_dps': 180.0,
                      'max_accel_dps2': 720.0}],
            'control': {'rate_hz': 100.0,
                        'tolerance_deg': 0.5,
                        'path': 'auto',
                        'move_timeout_s': 10.0,
                        'following_error_deg': 15.0,
                        'singular_tolerance_deg': 0.05},
            'analysis': {'region': 'pan=any, tilt=-30..90, roll=-20..20'}}
