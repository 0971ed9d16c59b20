"""The mechanism: kinematics, the joint-limit rule, calibration."""
