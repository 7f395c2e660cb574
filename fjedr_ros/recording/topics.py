"""The graph's topic names (absolute; remap with --ros-args -r). No ROS import: the report uses
them."""

from typing import Dict, Optional, Sequence

JOINT_STATES = '/fjedr/joint_states'  # measured q, q_dot (what a controller sees)
MOTOR_STATES = '/fjedr/motor_states'  # measured theta_m, theta_m_dot; effort: I_a
GROUND_TRUTH = '/fjedr/ground_truth/joint_states'  # the simulator's true q, q_dot
ACTUATOR = '/fjedr/actuator'  # fjedr_msgs/ActuatorState
REFERENCE = '/fjedr/reference'  # fjedr_msgs/Reference
INDEXES = '/fjedr/indexes'  # fjedr_msgs/Indexes
START = '/fjedr/start'  # std_msgs/Empty: start a plant with autostart false
# std_msgs/String: a node's name, once each of its readers of the plant's samples has matched a
# writer (nodes/readiness.py); a plant told to (start_after) waits for it before its first sample
READY = '/fjedr/ready'
CLOCK = '/clock'
VOLTAGE_COMMANDS = '/fjedr/voltage_commands'  # sensor_msgs/JointState: every joint's command, V
DIAGNOSTICS = '/diagnostics'
ROBOT_DESCRIPTION = '/robot_description'  # std_msgs/String: the URDF, as robot_state_publisher
# std_msgs/String, JSON: on two machines each launcher's run and what it computes (not recorded)
LAUNCHER_RUN = '/fjedr_launcher/run'


def voltage_command_topic(joint: str) -> str:
    return f'/fjedr/{joint}/voltage_command'


def applied_voltage_topic(joint: str) -> str:
    return f'/fjedr/{joint}/applied_voltage'


# The type of each of the project's own topics: the recorder records these with their own type,
# whatever else a stranger publishes on them (a String on an applied-voltage topic once took the
# plant's voltages out of a bag).
_OWN_TYPES = {
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    MOTOR_STATES: 'sensor_msgs/msg/JointState',
    GROUND_TRUTH: 'sensor_msgs/msg/JointState',
    ACTUATOR: 'fjedr_msgs/msg/ActuatorState',
    REFERENCE: 'fjedr_msgs/msg/Reference',
    INDEXES: 'fjedr_msgs/msg/Indexes',
    START: 'std_msgs/msg/Empty',
    READY: 'std_msgs/msg/String',
    CLOCK: 'rosgraph_msgs/msg/Clock',
    VOLTAGE_COMMANDS: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    ROBOT_DESCRIPTION: 'std_msgs/msg/String',
}


def own_topics(joints: Sequence[str], controller_nodes: Sequence[str]) -> Dict[str, str]:
    """Every topic of the project's with its type, for these joints and controller nodes."""
    topics = dict(_OWN_TYPES)
    for joint in joints:
        topics[voltage_command_topic(joint)] = 'std_msgs/msg/Float64'
        topics[applied_voltage_topic(joint)] = 'std_msgs/msg/Float64'
    for node in controller_nodes:
        topics[f'/{node}/state'] = 'fjedr_msgs/msg/ControllerState'
    return topics


def own_type(topic: str, joints: Sequence[str]) -> Optional[str]:
    """The message type of one of the project's topics (its joints' included), else None."""
    if topic in _OWN_TYPES:
        return _OWN_TYPES[topic]
    per_joint = {voltage_command_topic(j) for j in joints} | {
        applied_voltage_topic(j) for j in joints
    }
    if topic in per_joint:
        return 'std_msgs/msg/Float64'
    if topic.endswith('_controller/state') and topic.count('/') == 2:
        return 'fjedr_msgs/msg/ControllerState'
    return None
