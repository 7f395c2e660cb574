"""The graph's topic names (absolute; remap with --ros-args -r). No ROS import: the report uses them."""

JOINT_STATES = '/fjedr/joint_states'  # measured q, q_dot (what a controller sees)
MOTOR_STATES = '/fjedr/motor_states'  # measured theta_m, theta_m_dot; effort: I_a
GROUND_TRUTH = '/fjedr/ground_truth/joint_states'  # the simulator's true q, q_dot
ACTUATOR = '/fjedr/actuator'  # fjedr_msgs/ActuatorState
REFERENCE = '/fjedr/reference'  # fjedr_msgs/Reference
INDEXES = '/fjedr/indexes'  # fjedr_msgs/Indexes
START = '/fjedr/start'  # std_msgs/Empty: start a plant with autostart false
CLOCK = '/clock'


def voltage_command_topic(joint: str) -> str:
    return f'/fjedr/{joint}/voltage_command'


def applied_voltage_topic(joint: str) -> str:
    return f'/fjedr/{joint}/applied_voltage'
