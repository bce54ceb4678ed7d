# A short Section 4 style run for the node tests: surge only (DOF 1 of Table 3), the plant of
# config/jhu_rov.yaml, a 0.5 m / 10 s sinusoid from rest, 100 Hz control, 10 RK4 sub-steps.
# Gains k_p = 300 N/m, k_d = 600 N s/m (EL error dynamics (12): omega_n ~ 1.06 rad/s,
# damping ~ 1.03). The adaptive laws start from half the true parameters.
name: surge_short
plant: jhu_rov.yaml
dofs: [surge]
controller:
  law: el
  kp: [300.0]
  kd: [600.0]
  epsilon: [0.2]
  model: plant
  gamma: {mass: [2000.0], quadratic_drag: [2000.0], linear_drag: [200.0], buoyancy: [200.0]}
  psi_hat0: {mass: [133.15], quadratic_drag: [586.7], linear_drag: [0.0], buoyancy: [-0.98]}
reference: {type: sinusoid, amplitude: [0.5], period: [10.0], phase: [0.0], offset: [0.0]}
duration: 20.0
control_period: 0.01
plant_substeps: 10
initial_state: {position: [0.0], velocity: [0.0]}
