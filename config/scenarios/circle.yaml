# A circle at constant depth with the heading tangent: surge and yaw move together.
#
#   rov simulate config/scenarios/circle.yaml --out OUT     # one bag per law: OUT/pd/ ...
#
# A track of issue 12 for the body-frame kinematics: constant speed along the
# heading (surge) while the heading turns (yaw); in the world frame x and y are sinusoids.
# Like config/scenarios/section4.yaml, each number below is the output of the design rule
# written next to it; the plant and the gain rules are Section 4's. test/test_config_files.py
# checks that this file loads, that its reference is continuous and that its gains follow the
# rules from Table 3.
#
# Arrays are per DOF [surge, sway, heave, yaw]; the reference is in the world frame odom_ned
# (x north, y east, z down, heading psi about z down). SI units (m, rad, s, N, N m).
# The vehicle in the world (rov_sim.kinematics): pose in odom_ned, velocities in base_link_fsd,
# the errors of every law formed in body coordinates as (7) does.
kinematics: body
name: circle
description: >-
  Two laps of a 5 m circle at 0.25 m/s and 2 m depth, heading tangent, from rest to rest, under
  the six laws of Section 3 and PID (7); the vehicle starts off the track.
plant: jhu_rov.yaml            # Table 3, physical form
dofs: [surge, sway, heave, yaw]

# Reference (rov_control.core.tracks): knots every 0.1 s with the exact x_d, v_d, vd'.
reference:
  type: circle
  speed: 0.25                  # [m/s] U: below Section 4's peak 0.31 m/s, in Table 3's range
  radius: 5.0                  # [m] R = 20 U / omega_n: turn rate U / R = 0.05 rad/s, 20x
                               # below the gains' omega_n = 1 rad/s; U^2 / R = 0.0125 m/s^2
  depth: 2.0                   # [m] constant world z, clear of the surface
  start: [0.0, 0.0]            # [m] world (x, y); the centre is R to starboard: (0, 5)
  course: 0.0                  # [rad] first heading: north
  direction: right             # clockwise seen from above (psi grows, NED)
  laps: 2                      # the second lap is tracked after the transient of the first
  ramp: 10.0                   # [s] min-jerk ramps 0 -> U -> 0: peak along-track acceleration
                               # 1.875 U / ramp = 0.047 m/s^2, half of Section 4's 0.099 m/s^2
  knot_spacing: 0.1            # [s] the quintic between knots is within 1e-9 of the circle

# The vehicle starts at rest a little off the track start (0, 0, 2, 0): 0.5 m, -0.5 m, 0.2 m,
# 0.2 rad (11 deg) away, so every law has a transient to remove. (With gamma_b = kp, AEL and
# ANL then settle at the offset c ~ dx(0) / 2 that section4.yaml derives: ~0.25 m, 0.1 rad.)
initial_state:
  position: [0.5, -0.5, 2.2, 0.2]
  velocity: [0.0, 0.0, 0.0, 0.0]

# The track takes 2 laps 2 pi R / U + ramp = 261.3 s; 300 s adds 38.7 s at rest at the end
# (the last 10%, 30 s, is the final window of the metrics).
duration: 300.0                # [s]

control_period: 0.01           # [s] T, zero-order hold; Psi^ advances by Euler at T
plant_substeps: 10             # RK4 steps of T/10 per control period

controller:
  law: pd                      # replaced by the sweep below
  # Error feedback: section4.yaml's rule, unchanged: the linear error dynamics
  # m dx'' + kd dx' + kp dx = 0 of (12) (d_L = 0 in Table 3) get omega_n = 1 rad/s and zeta = 1:
  # kp = m omega_n^2, kd = 2 zeta omega_n m. omega_n is 20x the turn rate U / R
  # = 0.05 rad/s and 10x the ramp rate 1 / ramp = 0.1 1/s.
  kp: [266.3, 424.6, 1603.3, 98.04]       # [N/m, N/m, N/m, N m/rad] = m * 1 s^-2
  kd: [532.6, 849.2, 3206.6, 196.08]      # [N s/m, ..., N m s/rad]   = 2 m * 1 s^-1
  # PID (7): section4.yaml's rule, ki = (4/27) m: the error dynamics at a setpoint,
  # m s^3 + kd s^2 + kp s + ki = 0, get the roots -1/3, -1/3, -4/3 s^-1 (critically damped).
  ki: [39.45, 62.90, 237.5, 14.52]        # [N/(m s), ..., N m/(rad s)]  = (4/27) m * 1 s^-3
  # Adaptation gains Gamma: section4.yaml's values, reused, not recomputed. Its rule
  # gamma_i = lambda_i m / rms(X_i)^2 needs rms(X_i) > 0 over the reference, and here heave
  # holds a constant depth (rms(vd') = rms(v_d) = 0: gamma = infinity) and in
  # cruise the yaw rate is constant (psi_d'' = 0).
  # With these gamma the rates lambda_i = gamma_i rms(X_i)^2 / m [1/s] that this reference
  # gives (world frame, over the track) are
  #   lambda_m = 0.015, 0.008, 0, 0.001; lambda_dQ = 7.4, 7.7, 0, 0.52;
  #   lambda_dL = 6.0, 6.1, 0, 1.9   (surge, sway, heave, yaw)
  # against lambda_m = 0.5, lambda_dQ = 20, lambda_dL = 10 in Section 4: the adaptive laws learn
  # more slowly here, the mass most of all (the accelerations are 10-20x smaller). The sum of the
  # rates times T stays <= 0.3, as there. gamma_b = kp, as in Section 4.
  gamma:
    mass: [2.73e+4, 4.36e+4, 6.58e+5, 4.03e+4]
    quadratic_drag: [1.46e+6, 2.32e+6, 1.40e+8, 8.59e+6]
    linear_drag: [5.40e+4, 8.60e+4, 1.30e+6, 7.95e+4]
    buoyancy: [266.3, 424.6, 1603.3, 98.04]                # gamma_b = kp
  # eANL cross term eps [1/s]: section4.yaml's bounds depend on kp, kd, m only (eps < 1, < 1.5,
  # < 2); eps = 0.5 keeps a factor 2 on the tightest.
  epsilon: [0.5, 0.5, 0.5, 0.5]
  # EL and NL use the true plant parameters (exact model knowledge, as in Section 3.2-3.3).
  model: plant
  # Adaptive laws start with no prior knowledge, Psi^(0) = 0, the hardest start.
  psi_hat0:
    mass: [0.0, 0.0, 0.0, 0.0]
    quadratic_drag: [0.0, 0.0, 0.0, 0.0]
    linear_drag: [0.0, 0.0, 0.0, 0.0]
    buoyancy: [0.0, 0.0, 0.0, 0.0]

sweep:
  controller.law: [pd, pid, el, nl, ael, anl, eanl]
