# Monte Carlo robustness study (rov robustness): what the paper's conclusion says its
# simulations do not show -- sensor noise, thruster saturation, model error -- measured for the
# six laws of Section 3 and the PID baseline (7) on the four DOFs of Table 3.
#
#   rov robustness [--runs N] [--levels noise saturation model_error] [--out DIR] [--quick]
#
# Every run is section4.yaml (same reference, gains, ki, Gamma, eps) for `duration` seconds with
# one disturbance family moved off nominal at a time (one factor at a time), run once with the
# safeguards off (the paper's laws) and once with the `safeguards` below. Each of the `runs`
# Monte Carlo samples draws, from `seed`, the random background every level shares: a
# Gauss-Markov current of standard deviation `current_sigma` x the peak feed-forward thrust
# (correlation time `current_time_constant`), a random initial position error of standard
# deviation `initial_error` x the amplitude, and the sensor noise streams. The seven laws of one
# sample see the same background (common random numbers: law differences are not sampling noise).
#
# Levels are dimensionless, per DOF i (A_i amplitude, w = 2 pi / period of the reference):
#   noise        sigma_x = level A_i, sigma_v = level A_i w          (white, per sample)
#   saturation   |tau applied| <= level x the peak of m vd' + d_Q v_d|v_d| + b over the
#                reference (1.0: just enough for the feed-forward alone)
#   model_error  EL/NL model = level x plant Psi; adaptive Psi^(0) = level x plant Psi
base: section4.yaml
duration: 300.0                # [s]
plant_substeps: 1              # RK4 steps per 10 ms period (accuracy vs 10: see summary.md)
runs: 52                       # Monte Carlo samples; x 7 laws x 16 levels x 2 = 11648 runs
seed: 0
divergence_factor: 10.0        # a run whose true |x_d - x| exceeds this x A_i has diverged
current_sigma: 0.02            # background current, x peak feed-forward thrust
current_time_constant: 20.0    # [s]
initial_error: 0.05            # x A_i
levels:
  noise: [0.0, 0.001, 0.003, 0.01, 0.03, 0.1]
  saturation: [2.0, 1.5, 1.2, 1.0, 0.8]
  model_error: [0.25, 0.5, 0.75, 1.5, 2.0]
# The safeguarded configuration (adaptive laws only), relative to the plant's Psi_i:
safeguards:
  projection_factor: [0.1, 10.0]   # m^ in [0.1 m, 10 m], d_Q^, d_L^ in [0, 10 d_Q + ...],
                                   # |b^| <= 10 |b| + 0.01 x peak thrust
  dead_zone: 0.005                 # |e| < 0.005 A_i w: no update
  sigma: 0.01                      # [1/s] leakage towards Psi^(0)
  freeze_when_saturated: true
