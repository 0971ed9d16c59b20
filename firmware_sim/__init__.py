"""Simulated Dynamixel and Feetech servo firmware on a real serial bus.

The simulator speaks the servos' wire protocols byte for byte, keeps each
model's control table, moves the horn through the firmware's motion profile
and raises the faults real servos raise.  It knows nothing of gimbalctl.
"""
