# Gain search on the coupled vehicle (rov tune --vehicle-scenario): the gains of one law on the
# DOFs it drives (surge, sway, heave, yaw) that minimise the cost below over a Monte Carlo set
# of conditions, by CMA-ES (pycma) in log space around the vehicle scenario's own gains
# (config/scenarios/bluerov2_heavy.yaml: section4.yaml's rule with the vehicle's masses).
#
#   rov tune --vehicle-scenario bluerov2 --law anl --out DIR [--config tune_vehicle.yaml]
#            [--quick] [--seed N]
#
# writes DIR/controller.yaml (the controller node's parameters in vehicle mode, for
# --params-file), DIR/scenario.yaml (the vehicle scenario with the tuned gains, for rov run
# --vehicle-scenario and rov simulate), DIR/report.md (tuned vs the scenario's gains on
# held-out samples), DIR/convergence.png, DIR/tradeoff.png, DIR/candidates.csv. Every run is
# the scenario (its reference, vehicle, allocation, control period, RK4 sub-steps) for
# `duration` seconds; roll and pitch keep the scenario's law and gains.

duration: 120.0                # [s] per run: two laps of bluerov2_heavy.yaml's 60 s circle
                               # (the transient from the offsets is over in ~10 s at
                               # omega_n = 1 rad/s)
divergence_factor: 10.0        # a run whose |x_d - x| exceeds this x A_i has diverged

# The Monte Carlo set: every case x `runs` samples is evaluated for every candidate.
conditions:
  runs: 3                      # samples per case tuned on (streams 0 .. runs - 1)
  held_out: 8                  # samples per case of the report, streams runs .. runs + 7:
                               # never seen by the search
  seed: 0                      # random background of the samples; the search's is search.seed
  initial_position: 0.3        # [m] std per axis of the start off the reference's first point
  initial_heading: 0.2         # [rad] std of the start's heading error
  initial_tilt: 0.1            # [rad] std of the start's roll and of its pitch
  current_sigma: 0.05          # [m/s] std of a steady current, north and east (a quarter of
                               # the track's 0.21 m/s peak speed)
  # Each case: model_error, the EL/NL model = level x the vehicle's diagonal terms ({}:
  # nominal, the vehicle's own); the adaptive laws keep the scenario's Psi^(0).
  cases:
    - {}
    - {model_error: 0.5}

# J = mean over runs and driven DOFs of rms(x_d - x)_i / A_i
#   + effort_weight x mean over runs and driven DOFs of mean(tau_i^2) / tau_ff,i^2
# (A_i the reference amplitude, tau_ff,i the peak feed-forward of the diagonal model along the
# world reference; commanded wrench).
cost:
  effort_weight: 0.1

# A candidate is infeasible, whatever its J, if any run diverges, or if the allocation could
# not give the commanded wrench (the T200 limits) in more than this share of the samples.
constraints:
  max_saturation_share: 0.05

# CMA-ES over z = ln(g / g_0) per searched gain and driven DOF, g_0 the scenario's gain.
search:
  population: 10               # candidates per generation (one simulate_vehicle batch)
  generations: 15
  seed: 1                      # pycma's seed (>= 1)
  sigma0: 0.5                  # initial step of z (a factor e^0.5 = 1.6)
  bounds: [0.1, 10.0]          # each gain within [0.1, 10] x the scenario's
  start: 1.0                   # the search starts at start x the scenario's gains
  # The gains searched per law, each per driven DOF (gamma scales all four of diag(Gamma) of a
  # DOF together; gamma.mass etc. one each).
  gains:
    pd: [kp, kd]
    pid: [kp, kd, ki]
    el: [kp, kd]
    nl: [kp, kd]
    ael: [kp, kd, gamma]
    anl: [kp, kd, gamma]
    eanl: [kp, kd, gamma, epsilon]
