# What the actuator applied for the sample at header.stamp, one entry per joint.
std_msgs/Header header
string[] name
float64 u_max           # V, the limit
float64[] command        # u received, V
float64[] applied        # v = sat(u [+ phi]), V; |v| <= u_max
float64[] disturbance    # phi(t) at the sample, V (0 where none)
bool[] saturated         # |u [+ phi]| >= u_max
bool command_stale       # the command had gone stale (no valid one for command_timeout, after the first): the actuator held 0 V
bool held_for_strangers  # nodes not among command_sources published on a command topic: the actuator held 0 V
uint32 commands_beyond_limit  # over the run so far: finite commands beyond command_limit (saturated, or cut to 0 V)
uint32 late_samples      # over the run so far (real time): samples whose commands came after their tick (the previous was held)
uint32 missed_samples    # over the run so far (a rig): samples not taken (no reply from the board in time, or the bridge stalled): no state went out for them, and the duty before was held
