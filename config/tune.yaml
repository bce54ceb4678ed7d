# Gain search (rov tune): the gains of one law that minimise the cost below over a Monte Carlo
# set of conditions, by CMA-ES (pycma) in log space around section4.yaml's design rule
# (rov_control.core.design: k_p = m omega_n^2, k_d = 2 zeta omega_n m, k_i = (4/27) m omega_n^3,
# Gamma from the adaptation rates, eps = 0.5 omega_n).
#
#   rov tune section4 --law pd --out DIR [--dofs surge heave] [--config tune.yaml] [--quick]
#            [--seed N] [--scheduler tcp://HOST:PORT]
#
# writes DIR/controller.yaml (the tuned gains, for --params-file), DIR/report.md (tuned vs the
# design rule on held-out samples), DIR/convergence.png, DIR/tradeoff.png, DIR/candidates.csv.
# Every run is the scenario (its reference, plant, control period) for `duration` seconds.
# Levels and scales are those of config/scenarios/robustness.yaml, per DOF i with the reference
# amplitude A_i, w = 2 pi / period and tau_ff,i the peak feed-forward thrust
# max |m vd' + d_Q v_d|v_d| + d_L v_d + b| over the reference.

duration: 60.0                 # [s] per run: 3 periods of section4's 20 s sinusoid (section4
                               # runs 600 s; the transient from rest is over in ~10 s at
                               # omega_n = 1 rad/s, and a default search stays near a minute)
plant_substeps: 1              # RK4 steps per control period (robustness.yaml's choice)
divergence_factor: 10.0        # a run whose true |x_d - x| exceeds this x A_i has diverged

# The Monte Carlo set: every case x `runs` samples is evaluated for every candidate.
conditions:
  runs: 4                      # samples per case tuned on (streams 0 .. runs - 1)
  held_out: 16                 # samples per case of the report, streams runs .. runs + 15:
                               # never seen by the search
  seed: 0                      # random background of the samples (kernel streams, initial
                               # errors); the search's own seed is search.seed
  current_sigma: 0.02          # Gauss-Markov current, std x tau_ff
  current_time_constant: 20.0  # [s] its correlation time
  initial_error: 0.05          # initial position error, std x A_i
  # Each case sets levels of the robustness families; a family left out is nominal:
  #   noise        sigma_x = level A_i, sigma_v = level A_i w (white)
  #   saturation   |tau applied| <= level x tau_ff
  #   model_error  EL/NL model = level x plant Psi; adaptive Psi^(0) = level x plant Psi
  cases:
    - {noise: 0.003}                       # a good sensor
    - {noise: 0.01}                        # a poor one: high k_d amplifies it into tau
    - {noise: 0.003, saturation: 1.5}      # thrusters with 50% above the feed-forward
    - {noise: 0.003, model_error: 0.5}     # the model half the plant (EL, NL, Psi^(0))

# J = mean over runs and DOFs of rms(x_d - x)_i / A_i
#   + effort_weight x mean over runs and DOFs of mean(tau_i^2) / tau_ff,i^2
# (true errors; commanded thrust; both dimensionless). The design rule's effort term is ~0.5.
cost:
  effort_weight: 0.1

# A candidate is infeasible, whatever its J, if any of its runs diverges, or if in the cases
# with a thrust limit the thrust is clipped in more than this share of the steps in a DOF.
constraints:
  max_saturation_share: 0.05

# CMA-ES over z = ln(g / g_rule) per searched gain and DOF, z in [ln lo, ln hi].
search:
  population: 12               # candidates per generation (one kernel batch)
  generations: 25
  seed: 1                      # pycma's seed (>= 1; 0 would draw a random one)
  sigma0: 0.5                  # initial step of z (a factor e^0.5 = 1.6)
  bounds: [0.1, 10.0]          # each gain within [0.1, 10] x the design rule
  start: 1.0                   # the search starts at start x the design rule (evaluated first)
  # The gains searched per law, each per DOF (controller names; gamma scales all four of
  # diag(Gamma) of a DOF together, keeping the rule's ratios; gamma.mass etc. one each).
  gains:
    pd: [kp, kd]
    pid: [kp, kd, ki]
    el: [kp, kd]
    nl: [kp, kd]
    ael: [kp, kd, gamma]
    anl: [kp, kd, gamma]
    eanl: [kp, kd, gamma, epsilon]
