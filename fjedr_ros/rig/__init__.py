"""The physical rig: the serial protocol of its motor-controller board, calibration, the host side
of the link, and a device emulator that puts the core plant behind the same protocol. No rclpy."""
