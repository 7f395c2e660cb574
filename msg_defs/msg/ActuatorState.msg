# What the actuator applied for the sample at header.stamp, one entry per joint.
std_msgs/Header header
string[] name
float64 u_max           # V, the limit
float64[] command        # u received, V
float64[] applied        # v = sat(u [+ phi]), V; |v| <= u_max
float64[] disturbance    # phi(t) at the sample, V (0 where none)
bool[] saturated         # |u [+ phi]| >= u_max
bool command_stale       # the command had gone stale (no valid one for command_timeout, after the first): the actuator held 0 V
