# A Universal Robots UR5e (urdf/ur5e.urdf: its kinematics and inertias, and where each number comes from),
# every joint flexible and driven by a geared DC motor chosen by the rule of docs/parameters.md ("Drives for an
# arm from its URDF"): each joint's voltage -> acceleration gain stays within 0.90 and 1.12 over the reference,
# so the single link's FAT and DAFC gains serve on every joint. tools/size_drives.py writes the motor section
# (test_urdf.py checks that it is the rule's). Use: fjedr-sim --params params/ur5e.yaml
/**:
  ros__parameters:
    joint_names: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint]

plant_simulator:
  ros__parameters:
    sample_period: 0.01
    robot:
      model: urdf
      urdf: package://fjedr_ros/urdf/ur5e.urdf
      gravity: [0.0, 0.0, -9.81]     # m/s^2, the base upright
    link_friction: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]
    motor:                         # tools/size_drives.py params/ur5e.yaml
      stiffness: [305604.0, 553090.0, 126122.0, 3303.0, 760.571, 36.605]
      gear_ratio: [0.03333333333333333, 0.03333333333333333, 0.03333333333333333, 0.03333333333333333, 0.03333333333333333, 0.03333333333333333]
      rotor_inertia: [0.00602146, 0.00873907, 0.0088625, 0.00161589, 0.000410129, 3.20538e-06]
      rotor_damping: [2.0e-05, 2.0e-05, 2.0e-05, 2.0e-05, 2.0e-05, 2.0e-05]
      torque_constant: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
      back_emf_constant: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
      resistance: [0.435954, 0.271975, 0.339298, 2.03107, 8.01137, 954.683]
      inductance: [0.000435954, 0.000271975, 0.000339298, 0.00203107, 0.00801137, 0.954683]
    u_max: 12.0
    integration_substeps: 12       # with the two below: within 1e-6 rad of LSODA, the fastest so (docs/scaling.md)
    integration_refresh: 0.1       # looser than the default 0.001: more, cheaper steps, fewer remakes
    integration_refresh_limit: 0.3 # D(q) may move 30 % before the integrator is remade (docs/design.md)
    initial:
      positions: [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]
      hold_current: false
    disturbance:
      kind: none
      entry: command
      amplitude: [60.0, 60.0, 60.0, 60.0, 60.0, 60.0]
      time: [15.0, 15.0, 15.0, 15.0, 15.0, 15.0]
      frequency: 0.0
    sensor:
      position_resolution: 0.0
      position_noise: 0.0
      velocity: filtered
      velocity_cutoff: 20.0
      seed: 0
    timing: lockstep
    duration: 30.0
    autostart: true
    command_timeout: 0.05
    command_limit: 1000.0

trajectory_generator:
  ros__parameters:
    publish_period: 0.01
    # eq. (60) on every joint: q_d = offset - amplitude sin(2 pi t / 5), inside the joint limits (+-2 pi)
    shoulder_pan_joint:
      offset: 0.0
      sine_amplitudes: [-0.6]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    shoulder_lift_joint:
      offset: -1.2
      sine_amplitudes: [-0.3]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    elbow_joint:
      offset: 1.2
      sine_amplitudes: [-0.4]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    wrist_1_joint:
      offset: -1.57
      sine_amplitudes: [-0.5]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    wrist_2_joint:
      offset: -1.57
      sine_amplitudes: [-0.5]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0
    wrist_3_joint:
      offset: 0.0
      sine_amplitudes: [-0.6]
      sine_periods: [5.0]
      sine_phases: [0.0]
      step_size: 0.0
      step_time: 0.0

fat_controller:
  ros__parameters:
    gamma_p: [150.0, 150.0, 150.0, 150.0, 150.0, 150.0]
    gamma_d: [24.45, 24.45, 24.45, 24.45, 24.45, 24.45]
    fourier_period: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0]
    harmonics: 2
    adaptation_gain: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
    sigma: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    lyapunov_q: [1.0e6, 1.0]
    adapt: true
    initial_weight: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

dafc_controller:
  ros__parameters:
    k1: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    kp: [150.0, 150.0, 150.0, 150.0, 150.0, 150.0]
    kd: [24.45, 24.45, 24.45, 24.45, 24.45, 24.45]
    alpha: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    leakage: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    fuzzy_inputs: errors
    membership_width: 0.5
    centres_1: [-1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0]
    centres_2: [-1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 1.0]
    lyapunov_q: [1.0e4, 0.01]
    adapt: true
    initial_weight: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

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
