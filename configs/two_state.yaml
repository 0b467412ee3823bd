# Two-state system of Eq. (29) with the Fig. 5 / Fig. 6(b) perturbation.
# Paper: neutral stability at nu_x = nu_y = 1.175, unstable at 1.5 (exact: 1.17674).
name: two_state
description: "Eq. (29), delta_A = 0.05, delta_B = -0.05, delta_C = -0.05 (Figs. 5, 6b)"
model:
  A: [[1, 2], [1, 0.5]]
  B: [[1], [0]]
  C: [[0, 1]]
plant:
  perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}
design:
  lqr: {Q: identity, R: identity}
  kalman: {Q: identity, R: identity, rho: null}
  lyapunov_Q: identity
sweep:
  nu_x: {log: [1.0e-3, 1.0e3], num: 201}
  nu_y: {log: [1.0e-3, 1.0e3], num: 201}
