# The reference firmware on simavr (fjedr-rig-firmware, docs/firmware.md): what the ATmega328P's
# pins are wired to, with the plant of plant_simulator behind them. Use after single_link.yaml and
# rig.yaml; `fjedr-experiment --rig firmware` does. The bridge's calibration below is what
# fjedr-calibrate finds on this board (zeros) and what its datasheet figures give (gains).
rig_firmware:
  ros__parameters:
    reference_volts: 5.0           # AVcc: the ADC's reference and the potentiometers' supply
    joint_pot:
      volts_per_rad: [0.84258]     # 5 V over 340 degrees of electrical travel
      zero_volts: [1.25]           # the wiper at q = 0
      direction: [1.0]
    motor_pot:                     # on the gearbox output (r theta_m)
      volts_per_rad: [0.84258]
      zero_volts: [3.6621]
      direction: [-1.0]
    analog_noise: 0.0025           # V per conversion: half a step of the 10-bit ADC, enough to dither its 16-fold oversampling
    amplifier_volts: 12.0
    voltage_direction: [1.0]
    step: 0.001                    # s of the chip's time per exchange with the plant
    seed: 1

hardware_bridge:
  ros__parameters:
    port: /tmp/fjedr_rig           # the harness's symlink (the launcher gives each run its own)
    # s: simavr 1.6 times a byte as 11 bits (it counts a parity bit that 8N1 has not), so the
    # exchange's 27 bytes take 2.5 ms on its line (2.3 ms on a board's), and the chip's time may
    # trail the wall clock by a few of the harness's 1 ms steps when the machine is busy
    reply_timeout: 0.006
    calibration:
      # the firmware's 12-bit reading is 4 x the mean of 16 10-bit conversions, 1023 steps over 5 V:
      # 818.4 counts/V, so 1 / (0.84258 * 818.4) rad per count; the mean of a truncating ADC's
      # dithered codes is half a step low, 2 counts of the 12-bit reading
      joint_gain: [0.00145017]
      joint_zero: [1021.0]
      joint_direction: [1.0]
      motor_gain: [0.0435051]      # 30 x the joint's: the potentiometer is on the gearbox output
      motor_zero: [2995.1]
      motor_direction: [-1.0]
      amplifier_volts: 12.0
      voltage_direction: [1.0]
