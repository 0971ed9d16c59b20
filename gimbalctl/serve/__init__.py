"""``gimbalctl serve``: a long-running controller that holds the bus.

It runs the control loop without end and takes setpoints from a local
HTTP/WebSocket API (on a Unix socket, optionally loopback TCP) and from MAVLink
Gimbal Protocol v2.  This package imports nothing heavy itself: the CLI reaches
a running serve through :mod:`gimbalctl.serve.locate` and
:mod:`gimbalctl.serve.client` with the standard library only.
"""
