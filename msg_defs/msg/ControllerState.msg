# A controller's internal state after the step for the sample at header.stamp, one entry per joint.
std_msgs/Header header
string controller        # "dafc" or "fat"
string[] name
float64[] error          # e = q_d - q, rad
float64[] error_rate     # de/dt, rad/s
float64[] command        # u, V (before the actuator's limiter)
float64[] estimate       # FAT: the uncertainty estimate; DAFC: the fuzzy output y^T Psi; V
float64[] weight_norm    # norm of the adaptive weights
bool command_sent         # the command was sent (false: its joint state came more than arrival_limit late)
bool adaptation_held      # the step did not adapt over the interval before it: that interval was held at 0 V, or within hold_recovery of one (core/holds.py)
bool applied_given        # the step was given the actuator's report of the voltage it applied (a controller that reads Measurement.applied)
builtin_interfaces/Time applied_stamp  # that report's sample: the voltage over the interval from it to the next sample
