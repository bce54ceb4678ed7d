# A short run of the vehicle in the world for the node tests: all four DOFs of Table 3 with
# body kinematics, the heading swinging by 0.6 rad while surge and sway track sinusoids, so
# the pose rotates with the heading and the errors are formed in body coordinates (7).
# Gains: k_p = m, k_d = 2 m (section4.yaml's rule, rounded); PID's k_i = 0.2 m.
name: turn_short
plant: jhu_rov.yaml
kinematics: body
controller:
  law: el
  kp: [266.3, 424.6, 1603.3, 98.04]
  kd: [532.6, 849.2, 3206.6, 196.08]
  ki: [53.3, 84.9, 320.7, 19.6]
  epsilon: [0.5, 0.5, 0.5, 0.5]
  model: plant
  # Gamma: section4.yaml's rule gamma_i = lambda_i m / rms(X_i)^2 for this reference
  # (lambda = 0.5, 5, 2 1/s for m, d_Q, d_L; gamma_b = kp), rounded.
  gamma:
    mass: [1.7e+3, 1.7e+3, 1.1e+5, 230.0]
    quadratic_drag: [2.3e+4, 3.6e+4, 1.7e+7, 8.4e+3]
    linear_drag: [2.7e+3, 4.3e+3, 1.8e+5, 990.0]
    buoyancy: [266.3, 424.6, 1603.3, 98.04]
  psi_hat0:
    mass: [133.15, 212.3, 801.65, 49.02]
    quadratic_drag: [0.0, 0.0, 0.0, 0.0]
    linear_drag: [0.0, 0.0, 0.0, 0.0]
    buoyancy: [0.0, 0.0, 0.0, 0.0]
reference:
  type: sinusoid
  amplitude: [1.0, 0.8, 0.3, 0.6]
  period: [10.0, 8.0, 10.0, 6.0]
  phase: [0.0, 0.0, 0.0, 0.0]
  offset: [0.0, 0.0, 0.0, 0.0]
duration: 10.0
control_period: 0.01
plant_substeps: 10
initial_state: {position: [0.2, -0.2, 0.0, 0.3], velocity: [0.0, 0.0, 0.0, 0.0]}
