# A real single-link rig through hardware_bridge (docs/hardware.md): use it after single_link.yaml,
#   fjedr-experiment --rig serial --params params/single_link.yaml --params params/rig.yaml --params my_calibration.yaml
# The calibration values here are a starting point only: run fjedr-calibrate on your rig.
hardware_bridge:
  ros__parameters:
    port: /dev/ttyUSB0
    baud: 115200                   # bit/s; a sample exchange is 25 bytes: 2.2 ms at 115200
    sample_period: 0.01            # h, s
    reply_timeout: 0.004           # s; a later reply is a missed sample
    device_watchdog: 0.05          # s; the board zeroes the duty after 5 periods without a duty frame
    reconnect_period: 0.5          # s
    u_max: 12.0                    # V
    command_timeout: 0.05          # s: zero volts after 5 periods without a valid command
    command_limit: 1000.0          # V: a larger command is a fault, rejected
    duration: 30.0                 # s, then the bridge stops the board
    autostart: false               # wait for /fjedr/start
    sensor:
      velocity_cutoff: 20.0        # Hz, as the simulator's filtered differentiation
    disturbance:                   # added to the command before the limiter, as the paper's software did
      kind: none
      amplitude: [60.0]            # V
      time: [15.0]                 # s after the start
      frequency: 0.0
    calibration:
      joint_gain: [0.0014487]      # rad/count: a 340-degree potentiometer on a 12-bit ADC
      joint_zero: [1024.0]         # counts at q = 0 (link hanging down)
      joint_direction: [1.0]
      motor_gain: [0.043461]       # rad of theta_m per count: the potentiometer's 0.0014487 times 1/r = 30
      motor_zero: [3000.0]         # counts at theta_m = 0
      motor_direction: [-1.0]
      amplifier_volts: 12.0        # V at full duty (the H-bridge's supply)
      voltage_direction: [1.0]

metrics:
  ros__parameters:
    joint_state_topic: /fjedr/joint_states   # a rig has no ground truth: the error is the measured one
