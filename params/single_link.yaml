# The paper's experiment on the default single-link rig (docs/parameters.md says why each value).
/**:
  ros__parameters:
    joint_names: [joint1]

plant_simulator:
  ros__parameters:
    sample_period: 0.01            # h, s
    robot:
      model: single_link
      link_inertia: [1.5097]       # kg*m^2: tube 0.8 m x 30 x 2 mm, 1.4 kg payload, 4.2 kg counterweight
      link_mgl: [2.962]            # N*m
    link_friction: [0.01]          # N*m*s/rad
    motor:
      stiffness: [1500.0]          # N*m/rad
      gear_ratio: [0.0333333333333333]  # 1/30
      rotor_inertia: [2.0e-5]      # kg*m^2
      rotor_damping: [2.0e-5]      # N*m*s/rad
      torque_constant: [0.1]       # N*m/A
      back_emf_constant: [0.1]     # V*s/rad
      resistance: [2.0]            # ohm
      inductance: [0.002]          # H
    u_max: 12.0                    # V
    integration_substeps: 1
    initial:
      positions: [1.26]            # rad, q_d(0)
      hold_current: false
    disturbance:
      kind: none
      entry: command
      amplitude: [60.0]            # V
      time: [15.0]                 # s
      frequency: 0.0               # Hz
    sensor:
      position_resolution: 0.0     # rad per count; 0 = ideal ADC
      position_noise: 0.0          # rad
      velocity: filtered
      velocity_cutoff: 20.0        # Hz
      seed: 0
    timing: lockstep               # or realtime (wall clock)
    duration: 30.0                 # s of simulated time, then the node stops stepping (0: never)
    autostart: true                # false: wait for /fjedr/start (the launcher does this)
    command_timeout: 0.05          # s; real-time mode: zero volts after 5 periods without a command
    command_limit: 1000.0          # V; a larger command is a fault: rejected, never applied

trajectory_generator:
  ros__parameters:
    publish_period: 0.01           # s, real-time mode; with use_sim_time it follows /clock
    joint1:                        # eq. (60): q_d = 1.26 - 0.63 sin(2 pi t / 5)
      offset: 1.26
      sine_amplitudes: [-0.63]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0

fat_controller:
  ros__parameters:
    gamma_p: [150.0]
    gamma_d: [24.45]
    fourier_period: [5.0]          # s, the reference's period (0: take it from the trajectory)
    harmonics: 2                   # 1, sin, cos, sin 2wt, cos 2wt
    adaptation_gain: [50.0]        # Q_phi = 50 I5
    sigma: [0.0]
    lyapunov_q: [1.0e6, 1.0]       # see docs/parameters.md: sets the adaptation time constant
    adapt: true
    initial_weight: [0.0]

dafc_controller:
  ros__parameters:
    k1: [1.0]
    kp: [150.0]
    kd: [24.45]
    alpha: [2.0]
    leakage: [0.0]
    fuzzy_inputs: errors
    membership_width: 0.5
    centres_1: [-1.0, 0.0, 1.0]
    centres_2: [-1.0, 0.0, 1.0]
    lyapunov_q: [1.0e4, 0.01]      # FAT's Q / (alpha * Q_phi): the same adaptation gain
    adapt: true
    initial_weight: [0.0]

# Baselines the paper does not have (docs/parameters.md, "Baselines"): the FAT's error dynamics
# with no estimate, and a PID with anti-windup at the actuator's limit
pd_controller:
  ros__parameters:
    gamma_p: [150.0]               # the FAT's Gamma_p
    gamma_d: [24.45]               # the FAT's Gamma_d

pid_controller:
  ros__parameters:
    kp: [150.0]                    # V/rad, the FAT's Gamma_p
    ki: [150.0]                    # V/(rad*s): integral time T_i = kp / ki = 1 s
    kd: [24.45]                    # V*s/rad, the FAT's Gamma_d
    u_limit: [12.0]                # V, the plant's u_max: the applied voltage at it clamps the integral
    output_limit: [1000.0]         # V, the plant's command_limit: the most it commands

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
