"""Motion: trajectories, planned moves, keyframes, braking, streamed setpoints, inputs."""
