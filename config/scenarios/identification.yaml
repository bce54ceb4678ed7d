# Section 2 of the paper: identify the decoupled plant (3) of the JHU ROV from an open-loop
# sinusoidal thrust experiment, here on the simulated vehicle with the parameters of Table 3.
#
#   rov identify --experiment config/scenarios/identification.yaml --out BAG   # record it
#   rov identify BAG                                                           # identify
#
# Arrays are per DOF [surge, sway, heave, yaw]; SI units (N, N m, s, m/s, rad/s).
name: identification
description: >-
  Open-loop thrust tau_i(t) = mean_i + sum_c A_ci sin(2 pi t / P_ci) on each DOF of the JHU ROV
  (Table 3), odometry at 100 Hz with white velocity noise of 1 cm/s (1 deg/s in yaw).
plant: ../jhu_rov.yaml

# Thrust design: all four parameters of (6) must be excited independently.
# - A non-zero mean separates the buoyancy b (a constant) from the thrust coefficient 1/m.
# - Three incommensurate periods (25, 7.7, 3.1 s): the slow one drives speed (drag d_Q v|v|
#   dominates, peak |v| ~ 0.35 m/s, 0.35 rad/s, inside the low-speed range of the paper), the
#   fast one accelerates (m v' dominates: m omega |v| is ~3x the drag there), and the mix makes
#   the speed amplitude vary, which separates d_Q v|v| from d_L v.
# Amplitudes scale with each DOF's drag d_Q so that every DOF reaches about the same speeds.
thrust:
  mean: [30.0, 54.0, 45.0, 4.8]                  # [N, N, N, N m]
  sinusoids:
    - amplitude: [80.0, 145.0, 120.0, 12.8]      # ~ peak speed through the drag
      period: [25.0, 25.0, 25.0, 25.0]           # [s]
      phase: [0.0, 0.0, 0.0, 0.0]                # [rad]
    - amplitude: [50.0, 90.0, 75.0, 8.0]
      period: [7.7, 7.7, 7.7, 7.7]
      phase: [0.5, 0.5, 0.5, 0.5]
    - amplitude: [40.0, 70.0, 120.0, 6.4]        # heave: larger, its mass is 6x surge's
      period: [3.1, 3.1, 3.1, 3.1]
      phase: [1.0, 1.0, 1.0, 1.0]
duration: 600.0                # [s]
sample_period: 0.01            # [s] thrust held per sample (zero-order hold), odometry rate
substeps: 10                   # RK4 steps per sample
initial_state:
  position: [0.0, 0.0, 0.0, 0.0]
  velocity: [0.0, 0.0, 0.0, 0.0]
# Measurement noise on the recorded twist: 1 cm/s in surge, sway, heave; 1 deg/s in yaw.
noise:
  velocity_sigma: [0.01, 0.01, 0.01, 0.017453292519943295]   # [m/s, m/s, m/s, rad/s]
  seed: 1
