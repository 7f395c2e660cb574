# The device emulator (fjedr-rig-emulator): the board the bridge talks to, with the plant of
# plant_simulator behind it. Use after single_link.yaml and rig.yaml; `fjedr-experiment --rig emulator`
# does. The bridge's calibration in rig.yaml is what fjedr-calibrate finds on this board.
rig_emulator:
  ros__parameters:
    adc_bits: 12
    adc_noise: 0.5                 # counts (standard deviation)
    joint_pot:
      rad_per_count: [0.0014487]   # 340 degrees over 4096 counts
      zero_count: [1024.0]
      direction: [1.0]
    motor_pot:                     # on the gearbox output (r theta_m)
      rad_per_count: [0.0014487]
      zero_count: [3000.0]
      direction: [-1.0]
    amplifier_volts: 12.0
    voltage_direction: [1.0]
    duty_full_scale: 10000         # 0.01 % steps: 1.2 mV
    step: 0.001                    # s: the plant integrates in 1 ms steps; events are resolved to them
    seed: 1

hardware_bridge:
  ros__parameters:
    port: /tmp/fjedr_rig           # the emulator's symlink (the launcher gives each run its own)
