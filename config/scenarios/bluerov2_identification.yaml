# Section 2's identification on the coupled BlueROV2 Heavy (issue 26): a closed-loop excitation
# track from which `rov identify` fits the decoupled model (3) per DOF, to be compared with the
# vehicle's own diagonal terms (config/vehicles/bluerov2_heavy.yaml).
#
#   rov simulate config/scenarios/bluerov2_identification.yaml --out BAG   # record it
#   rov identify BAG                                                        # identify
#
# Open loop, as the paper's experiment runs on the JHU ROV, the coupled vehicle would drift in
# heading and position (nothing holds it); here PD holds roll and pitch at zero and drives
# surge, sway, heave and yaw along rest-to-rest minimum-jerk segments, so the excitation needs
# no model of the vehicle. What identification needs of it (Section 2): accelerations (the
# mass), speeds of different sizes (quadratic against linear drag) and time at rest (the
# constant b). Arrays as in bluerov2_heavy.yaml: controller per DOF [surge, sway, heave, roll,
# pitch, yaw]; reference per world DOF [north, east, down, heading]; SI units.
name: bluerov2_identification
description: >-
  PD on the coupled BlueROV2 Heavy along 4 s rest-to-rest segments of different lengths in
  north, east, down and heading (two 32 s cycles), for identifying the decoupled model per DOF.
vehicle: ../vehicles/bluerov2_heavy.yaml

# Waypoints every h = 4 s: x_k,i = offset_i + A_i c[(k p_i) mod 8], c = [1, -0.5, -0.25, 0.75,
# -1, 0.5, 0.25, -0.75], A = [0.7, 1.2, 1.0 m, 0.5 rad], p = [1, 3, 5, 7] (odd: each DOF visits
# the eight values in its own order, so the DOFs' steps are not proportional), offset (0, 0,
# 2 m, 0), and x_0 the start (0, 0, 2 m, 0). The steps |x_k+1 - x_k| range over 0.18-1.23 m
# (surge), 0.3-0.9 m (sway), 0.25-0.75 m (heave), 0.13-0.88 rad (yaw): a minimum-jerk segment
# peaks at 1.875 step / h, so up to 0.57, 0.42, 0.35 m/s and 0.41 rad/s, with 5.77 step / h^2
# (up to 0.44 m/s^2) of acceleration; surge's largest needs about 60 N, inside the four
# horizontal T200s' ~110 N.
reference:
  type: waypoints
  times: [0, 4, 8, 12, 16, 20, 24, 28, 32, 36, 40, 44, 48, 52, 56, 60, 64]   # [s]
  positions:                                  # [m, m, m, rad]
    - [0, 0, 2, 0]
    - [-0.35, 0.9, 2.5, -0.375]
    - [-0.175, 0.3, 1.75, 0.125]
    - [0.525, -0.6, 1.25, 0.25]
    - [-0.7, -1.2, 1, -0.5]
    - [0.35, -0.9, 1.5, 0.375]
    - [0.175, -0.3, 2.25, -0.125]
    - [-0.525, 0.6, 2.75, -0.25]
    - [0.7, 1.2, 3, 0.5]
    - [-0.35, 0.9, 2.5, -0.375]
    - [-0.175, 0.3, 1.75, 0.125]
    - [0.525, -0.6, 1.25, 0.25]
    - [-0.7, -1.2, 1, -0.5]
    - [0.35, -0.9, 1.5, 0.375]
    - [0.175, -0.3, 2.25, -0.125]
    - [-0.525, 0.6, 2.75, -0.25]
    - [0.7, 1.2, 3, 0.5]

initial_state:                 # at rest on the track's start
  position: [0.0, 0.0, 2.0]
  attitude: [0.0, 0.0, 0.0]
  velocity: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]

allocation: scaled
duration: 68.0                 # [s] the two cycles and 4 s at rest on the last waypoint
control_period: 0.01           # [s]; /odom at 100 Hz, as the JHU experiment records
plant_substeps: 10

controller:
  law: pd
  # bluerov2_heavy.yaml's gains (kp = m omega_n^2, kd = 2 m omega_n of the diagonal masses,
  # omega_n = 1 rad/s; roll and pitch 4 rad/s): any stable gains excite; these are the
  # tracking study's. ki, gamma and epsilon are unused by PD; zero.
  kp: [19.86, 20.62, 32.18, 7.184, 5.84, 0.592]
  kd: [39.72, 41.24, 64.36, 3.592, 2.92, 1.184]
  ki: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  gamma:
    mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    quadratic_drag: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    linear_drag: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    buoyancy: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
  epsilon: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
  psi_hat0:
    mass: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    quadratic_drag: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    linear_drag: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    buoyancy: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
