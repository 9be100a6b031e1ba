env:
  approach_distance: 0.005
  approach_force: 2.0
  approach_speed: 0.005
  backend: pybullet
  bias_force: 12.0
  bias_force_range: null
  contact_loss_steps: 3
  contour_options: {}
  force_ceiling_n: 23.0
  force_noise_std: 0.1
  force_noise_std_range: null
  friction: 0.07
  friction_range: null
  history: 4
  max_episode_steps: null
  max_force: null
  max_normal_speed: 0.1
  measurement_delay: 0
  measurement_delay_range: null
  min_force: 1.0
  period: 0.028
  preview_model: geometry
  preview_steps: 5
  preview_stiffness: null
  saturation_steps: 3
  sensor_range: 200.0
  start: contact
  stiffness: 13850.0
  stiffness_range: null
  tangential_speed_draw: uniform
  tangential_speed_range: null
  tool_radius: 0.005
  workspace_margin: 0.02
execution:
  executor: local
  ray_address: null
  workers: 1
experiment:
  backend: pybullet
  controllers:
  - fep_nopreview
  - fdp_nopreview
  env_options: {}
  path_controllers: []
  preview_model: geometry
  preview_steps: 5
  preview_study:
    controllers:
    - fep
    - fdp
    enabled: false
    preview_steps:
    - 0
    - 1
    - 2
    - 3
    - 4
    - 5
    - 6
    - 7
    - 8
    - 9
    - 10
    - 11
    - 12
    - 13
    - 14
    - 15
    - 16
    - 17
    - 18
    - 19
    - 20
    seeds:
    - 0
    - 1
    - 2
    tasks:
    - step
    - curved
  reference_controller: fdp
  search:
    coarse_step_m_s: 0.01
    low_speeds_m_s:
    - 0.002
    - 0.005
    maximum_m_s: 0.5
    probe_above: 3
    resolution_m_s: 0.001
    start_m_s: 0.01
  seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
  sweep_speeds_m_s:
  - 0.01
  - 0.02
  - 0.03
  - 0.04
  - 0.05
  - 0.06
  - 0.07
  - 0.08
  - 0.09
  - 0.1
  tasks:
  - straight
  - step
  - curved
  - random
  trace_seed: 0
  trace_speed_m_s: 0.02
  training_seeds:
  - 0
  - 1
  - 2
  - 3
  - 4
