"""The control loop: its cycle on measured time, its timing, its telemetry."""
