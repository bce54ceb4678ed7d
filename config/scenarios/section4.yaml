# Section 4 of the paper: the six laws of Section 3 and the PID baseline (7) on the four DOFs
# of the JHU ROV (Table 3), each tracking a low-speed sinusoid, simulated as sampled data
# (docs/design.md).
#
#   rov simulate config/scenarios/section4.yaml --out OUT     # one bag per law: OUT/pd/ ...
#
# The paper gives no reference, gains or initial state for its simulations; everything below is
# chosen here, and each number is the output of the design rule written next to it. The tests in
# test/core/test_paper_claims.py assert Section 4's claims on exactly this file.
#
# Arrays are per DOF [surge, sway, heave, yaw]; SI units (m, rad, s, N, N m).
name: section4
description: >-
  Section 4 study: PD (8), EL (11), NL (15), AEL (20)+(25), ANL (27)+(31) and eANL (27)+(34),
  and the PID baseline (7), on all four DOFs of Table 3, sinusoidal references, start at rest,
  no prior parameter knowledge.
plant: jhu_rov.yaml            # Table 3, physical form
dofs: [surge, sway, heave, yaw]
# The paper's Section 4 simulates each DOF on its own, x_i' = v_i (no rotation by the heading);
# `body` (the default) would put the vehicle in the world (rov_sim.kinematics).
kinematics: decoupled

# Reference: x_d = A sin(2 pi t / P). Low speed, as in the paper's setting (peak speeds
# A 2 pi / P = 0.31, 0.31, 0.16 m/s, 0.16 rad/s, inside the range the identification of Table 3
# covers). One period P = 20 s for every DOF: with the gains below made dimensionless by m (and,
# for Gamma, by the reference), the error dynamics of every DOF are then the same up to scale,
# so a single 60 s analysis window holds a whole number (3) of periods in every DOF. (With 30 s
# in heave and yaw, AEL converged about 3x slower there in 600 s.)
reference:
  type: sinusoid
  amplitude: [1.0, 1.0, 0.5, 0.5]    # [m, m, m, rad]; heave and yaw half (0.5 rad = 29 deg)
  period: [20.0, 20.0, 20.0, 20.0]   # [s]
  phase: [0.0, 0.0, 0.0, 0.0]        # x_d(0) = 0, v_d(0) = A 2 pi / P
  offset: [0.0, 0.0, 0.0, 0.0]

# The vehicle starts at rest at the origin: dx(0) = 0, dv(0) = v_d(0) != 0, so every law has a
# transient to remove.
initial_state:
  position: [0.0, 0.0, 0.0, 0.0]
  velocity: [0.0, 0.0, 0.0, 0.0]

duration: 600.0                # [s]
control_period: 0.01           # [s] T, zero-order hold; Psi^ advances by Euler at T
plant_substeps: 10             # RK4 steps of T/10 per control period

controller:
  law: pd                      # replaced by the sweep below
  # Error feedback, the same rule for every law: the linear error dynamics
  # m dx'' + kd dx' + kp dx = 0 of (12) (d_L = 0 in Table 3) get natural frequency
  # omega_n = 1 rad/s and damping zeta = 1:  kp = m omega_n^2,  kd = 2 zeta omega_n m.
  # omega_n T = 0.01, far inside the sampled-data limit; omega_n = 1 rad/s is about 3x the
  # reference frequency 2 pi / 20 s = 0.314 rad/s.
  kp: [266.3, 424.6, 1603.3, 98.04]       # [N/m, N/m, N/m, N m/rad] = m * 1 s^-2
  kd: [532.6, 849.2, 3206.6, 196.08]      # [N s/m, ..., N m s/rad]   = 2 m * 1 s^-1
  # PID (7) only (the other laws do not read it): with the integral I = int dx dt the error
  # dynamics at a setpoint (linearised, d_L = 0) are m s^3 + kd s^2 + kp s + ki = 0, i.e.
  # s^3 + 2 s^2 + s + c = 0 with ki = c m. Routh: stable for c < kd kp / m^2 = 2. Every c
  # < 4/27 leaves a real root slower than 1/3 s^-1; every c > 4/27 a complex pair with Re > -1/3
  # (c = 0.3: zeta 0.60, Re -0.27; c = 1: zeta 0.16). c = 4/27 = 0.148 gives the roots
  # -1/3, -1/3, -4/3 s^-1 exactly, (s + 1/3)^2 (s + 4/3): critically damped, the fastest decay
  # of the slowest mode (time constant 3 s) these kp, kd allow, 13.5x below the Routh limit.
  # The price on the sinusoid: the error of the linear loop to a force at w = 2 pi / 20 s is
  # |jw P(jw)| / |jw P(jw) + c| = 1.20x PD's (P = s^2 + 2 s + 1), the integral's phase lag.
  ki: [39.45, 62.90, 237.5, 14.52]        # [N/(m s), ..., N m/(rad s)]  = (4/27) m * 1 s^-3
  # Adaptation gains Gamma = diag(gamma) of (25), (31), (34). Psi^_i enters dv' through
  # X_i / m, and Psi^_i' = gamma_i X_i dv, so lambda_i = gamma_i rms(X_i)^2 / m [1/s] is the
  # rate at which Psi^_i is corrected; gamma_i = lambda_i m / rms(X_i)^2 with rms over the
  # reference: rms(vd') = A w^2 / sqrt 2, rms(v_d|v_d|) = A^2 w^2 sqrt(3/8),
  # rms(v_d) = A w / sqrt 2 (w = 2 pi / P). Chosen rates, the same in every DOF:
  #   lambda_m = 0.5, lambda_dQ = 20, lambda_dL = 10 [1/s]; buoyancy gamma_b = kp.
  # The sum of the rates times T stays ~0.3 (peak ~0.6), well below the Euler stability limit
  # of 2; lambda_dQ > lambda_dL because v_d|v_d| and v_d are 98% correlated over a sinusoid and
  # only their difference identifies the split of drag between d_Q and d_L. In a tuning sweep
  # 10x these rates lost stability (sampled data) in heave and yaw under ANL and eANL; equal
  # rates (20, 20, 20), or a larger lambda_m, left AEL 1.4-5x slower.
  # gamma_b = kp makes the buoyancy estimate b^(t) = b^(0) + kp (dx(t) - dx(0)) act like a
  # second proportional gain; for AEL/ANL the position error then settles at
  #   c = (gamma_b (dx(0) - T dv(0) / 2) - (b^(0) - b)) / (kp + gamma_b)
  # (the T dv(0)/2 term is the Euler sum of dv against its integral), which is not zero.
  gamma:
    mass: [2.73e+4, 4.36e+4, 6.58e+5, 4.03e+4]             # lambda_m = 0.5 1/s
    quadratic_drag: [1.46e+6, 2.32e+6, 1.40e+8, 8.59e+6]   # lambda_dQ = 20 1/s
    linear_drag: [5.40e+4, 8.60e+4, 1.30e+6, 7.95e+4]      # lambda_dL = 10 1/s
    buoyancy: [266.3, 424.6, 1603.3, 98.04]                # gamma_b = kp
  # eANL cross term eps [1/s]: (33) is positive definite for eps < sqrt(kp/m) = 1; (35) needs
  # kd + d_L - eps m = 1.5 m > 0; the linearised buoyancy loop (an integral action of gain
  # eps gamma_b) is stable for eps gamma_b < kd kp / m, i.e. eps < 2. eps = 0.5 keeps a factor 2
  # on the tightest of the three.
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
