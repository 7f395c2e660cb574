# A 2-link planar arm in a vertical plane. Its motors have heavier rotors than the single-link rig
# (J/r^2 about 1.1 and 1.35 kg*m^2) so that, as there, the voltage -> acceleration gain is about
# 1 rad/s^2 per volt on both joints, whatever the configuration: the FAT gains assume it.
# Use alone: fjedr-sim --params params/two_link.yaml (docs/parameters.md says why each value).
/**:
  ros__parameters:
    joint_names: [shoulder, elbow]

plant_simulator:
  ros__parameters:
    sample_period: 0.01
    robot:
      model: planar_arm
      lengths: [0.5, 0.4]          # m
      masses: [1.5, 0.8]           # kg
      com: [0.25, 0.2]             # m
      com_inertias: [0.031, 0.011] # kg*m^2 (slender tubes: m l^2 / 12)
    link_friction: [0.01, 0.01]
    motor:
      stiffness: [5000.0, 5000.0]
      gear_ratio: [0.0333333333333333, 0.0333333333333333]
      rotor_inertia: [1.2e-3, 1.5e-3]
      rotor_damping: [2.0e-5, 2.0e-5]
      torque_constant: [0.1, 0.1]
      back_emf_constant: [0.1, 0.1]
      resistance: [2.0, 2.0]
      inductance: [0.002, 0.002]
    u_max: 12.0
    integration_substeps: 3        # the 30 s FAT closed loop within 1e-6 rad of LSODA's (2: 2.2e-6; docs/scaling.md)
    initial:
      positions: [0.8, 0.4]
      hold_current: false
    disturbance:
      kind: none
      entry: command
      amplitude: [60.0, 60.0]
      time: [15.0, 15.0]
      frequency: 0.0
    sensor:
      position_resolution: 0.0
      position_noise: 0.0
      velocity: filtered
      velocity_cutoff: 20.0
      seed: 0
    timing: lockstep               # or realtime (wall clock)
    duration: 30.0                 # s of simulated time, then the node stops stepping (0: never)
    autostart: true                # false: wait for /fjedr/start (the launcher does this)
    command_timeout: 0.05          # s; real-time mode: zero volts after 5 periods without a command
    command_limit: 1000.0          # V; a larger command is a fault: rejected, never applied

trajectory_generator:
  ros__parameters:
    publish_period: 0.01           # s, real-time mode; with use_sim_time it follows /clock
    shoulder:
      offset: 0.8
      sine_amplitudes: [-0.4]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    elbow:
      offset: 0.4
      sine_amplitudes: [0.3]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0

fat_controller:
  ros__parameters:
    gamma_p: [150.0, 150.0]
    gamma_d: [24.45, 24.45]
    fourier_period: [5.0, 5.0]
    harmonics: 2
    adaptation_gain: [50.0, 50.0]
    sigma: [0.0, 0.0]
    lyapunov_q: [1.0e6, 1.0]
    adapt: true
    initial_weight: [0.0, 0.0]

dafc_controller:
  ros__parameters:
    k1: [1.0, 1.0]
    kp: [150.0, 150.0]
    kd: [24.45, 24.45]
    alpha: [2.0, 2.0]
    leakage: [0.0, 0.0]
    fuzzy_inputs: errors
    membership_width: 0.5
    centres_1: [-1.0, 0.0, 1.0, -1.0, 0.0, 1.0]
    centres_2: [-1.0, 0.0, 1.0, -1.0, 0.0, 1.0]
    lyapunov_q: [1.0e4, 0.01]
    adapt: true
    initial_weight: [0.0, 0.0]

metrics:
  ros__parameters:
    joint_state_topic: /fjedr/ground_truth/joint_states
    window_start: 15.0
    window_end: 30.0

recorder:
  ros__parameters:
    storage: mcap                  # or sqlite3
    topics: ['/clock', '/robot_description', '/diagnostics', '/fjedr/*', '/*_controller/state']
    # output: the bag folder, given per run (fjedr-experiment does; -p output:=PATH by hand)
