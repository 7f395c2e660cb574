# The simulator seen through the rig's sensor: the emulated board's potentiometer counts and ADC
# noise (rig_emulator.yaml) and the bridge's velocity filter (rig.yaml). fjedr-tune tunes and
# judges every controller through it (core/tuning_scenarios.RIG_SENSOR, which test_tuning holds
# to this file); to run a held-out row of docs/tuning.md, pass it after the robot's file:
#   fjedr-sim --params params/single_link.yaml --params params/rig_sensor.yaml --params tuned.yaml
plant_simulator:
  ros__parameters:
    sensor:
      position_resolution: 0.0014487   # rad per count: 340 degrees over 4096 counts
      position_noise: 0.00072435       # rad: half a count (standard deviation)
      velocity: filtered
      velocity_cutoff: 20.0            # Hz
