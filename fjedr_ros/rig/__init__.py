"""The physical rig: the serial protocol of its motor-controller board, calibration, the host side
of the link, and a device emulator that puts the core plant behind the same protocol. No rclpy."""

from typing import Any, Mapping

from ..core.errors import ParameterError


def require_command_entry(plant: Mapping[str, Any], name: str) -> None:
    """A rig injects a disturbance only at the command (software, before the amplifier): refuse
    one configured in the armature circuit, naming the parameter `name`."""
    if plant['disturbance.kind'] != 'none' and plant['disturbance.entry'] != 'command':
        raise ParameterError(
            name,
            "is 'armature': a rig has no way to inject a voltage into its armature "
            "circuit; use entry 'command' (the bridge adds it to the command)",
        )
