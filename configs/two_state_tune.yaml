# Robust choice of nu for the two-state system of Eq. (29) (ocmsweep tune, issue 23).
# The true plant is only known to lie in the box delta_A in [0, 0.05], delta_B in [-0.05, 0]
# with delta_C = -0.05: the Fig. 5 / Fig. 6(b) plant is one of its corners.  The tool finds
# the nu stable for every plant of the box (exact ends, worst corner named), the worst-case
# delay margin and tracking error at each candidate, and the nu with the largest worst-case
# delay margin that keeps 25 % from the robust boundary; then simulates the adaptive law at
# finite Gamma there on the worst-case plant.
name: two_state_tune
description: "Eq. (29), delta_A in [0, 0.05], delta_B in [-0.05, 0], delta_C = -0.05"
model:
  A: [[1, 2], [1, 0.5]]
  B: [[1], [0]]
  C: [[0, 1]]
design:
  lqr: {Q: identity, R: identity}
  kalman: {Q: identity, R: identity, rho: null}
  lyapunov_Q: identity
tune:
  perturbations: {delta_A: [0.0, 0.05], delta_B: [-0.05, 0.0], delta_C: -0.05}
  nu: {log: [1.0e-3, 1.0e3], num: 201}      # candidates along nu_x = nu_y
  objective: delay_margin                   # maximise the worst-case t_d over the box
  require: {delay_margin: 0.05}             # worst-case t_d >= 0.05 s
  boundary_factor: 1.25                     # stay 25 % inside the robust stable set
  search: {grid: 5, starts: 3, audit: 64, candidate_grid: 3, candidate_starts: 2}
  check:                                    # Fig. 5 settings: Gamma = 1e4, x(0) = [10, -1]
    gamma_x: 1.0e4
    gamma_y: 1.0e4
    x0: [10.0, -1.0]
    t_final: 30.0
