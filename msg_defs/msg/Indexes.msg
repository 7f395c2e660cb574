# Performance indexes over [window_start, window_end] (eqs. 61-62 and more), one entry per joint.
std_msgs/Header header
string[] name
float64 window_start     # s
float64 window_end       # s
uint32 sample_count      # samples inside the window so far
bool complete            # the window has been covered
float64[] max_abs_e      # rad
float64[] rms_e          # rad, eq. (62)
float64[] iae            # rad*s
float64[] peak_abs_v     # V
float64[] rms_v          # V
float64[] saturation_fraction
# Over the whole run so far (not only the window): the episodes in which the plant held 0 V for a
# stale command. A run with any is not the controller's alone; its results say so.
uint32 stale_command_episodes
float64 stale_command_seconds   # s, their time in all
# Over the whole run too: the other reasons its results are not the controller's alone
# (core/metrics.RunHealth), from the actuator's reports
uint32 samples                  # samples of the run so far
uint32 stranger_episodes        # episodes in which it held 0 V for nodes not among command_sources
float64 stranger_seconds        # s
uint32 commands_beyond_limit    # finite commands beyond command_limit
uint32 late_samples             # real time: samples whose commands came after their tick
uint32 missed_samples           # a rig: samples not taken (no reply in time, or the bridge stalled); none of them is in `samples`
