"""Messages from and to the core's values: stamps, joint states, finite vectors."""

import math

import numpy as np
from fjedr_msgs.msg import ActuatorState, Reference
from sensor_msgs.msg import JointState

from ..core.actuator import at_limit
from ..core.stamps import fits_time


def time_from_ns(ns):
    """builtin_interfaces/Time of a stamp in ns; ValueError if it does not fit (int32 seconds:
    once a look-ahead past 2**31 s wrapped to a negative stamp)."""
    from builtin_interfaces.msg import Time

    if not fits_time(ns):
        raise ValueError(f'{ns * 1e-9:.9g} s does not fit builtin_interfaces/Time (0 to 2**31 s)')
    return Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _per_joint(msg, stamp, names, **vectors):
    """A stamped message with one value per joint in each of its vector fields."""
    msg.header.stamp = stamp
    msg.name = list(names)
    for field, values in vectors.items():
        setattr(msg, field, [float(x) for x in values])
    return msg


def joint_state(stamp, names, position, velocity, effort=()):
    return _per_joint(
        JointState(), stamp, names, position=position, velocity=velocity, effort=effort
    )


def reference(stamp, names, q, qd, qdd):
    """fjedr_msgs/Reference of one sample's q_d, q_d_dot and q_d_ddot per joint."""
    return _per_joint(Reference(), stamp, names, position=q, velocity=qd, acceleration=qdd)


def actuator_state(stamp, names, u, v, phi, u_max):
    """What the actuator did at a sample: the commands, the voltages applied (saturated at u_max,
    as core/actuator.at_limit judges it) and the disturbance (per joint)."""
    msg = ActuatorState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.u_max = u_max
    msg.command = [float(x) for x in u]
    msg.applied = [float(x) for x in v]
    msg.disturbance = [float(x) for x in np.broadcast_to(phi, (len(names),))]
    msg.saturated = [bool(x) for x in at_limit(v, u_max)]
    return msg


def finite_vector(values, n):
    """The values as floats if there are n of them and all are finite, else None."""
    if len(values) != n:
        return None
    out = [float(x) for x in values]
    return out if all(math.isfinite(x) for x in out) else None


def topic_writers(node, topic):
    """The writers the graph lists on `topic`, as the core's judges take them (full node name,
    endpoint GID)."""
    from ..core.command_sources import Writer

    return [
        Writer(f'{i.node_namespace.rstrip("/")}/{i.node_name}', tuple(i.endpoint_gid))
        for i in node.get_publishers_info_by_topic(topic)
    ]
