# Transient metrics of the Fig. 5 case (Eq. 29, delta_A = 0.05, delta_B = delta_C = -0.05,
# x(0) = [10, -1], Gamma_x = 1e4 I, Gamma_y = 1e4 at gamma_scale 1) over nu, Gamma scale, tau.
# The paper names this map as future work (Section VI).
name: two_state_transient
description: "Eq. (29) Fig. 5 case: peak |u|, |y|, settling, activity > 10 Hz, final gains"
model:
  A: [[1, 2], [1, 0.5]]
  B: [[1], [0]]
  C: [[0, 1]]
plant:
  perturbation: {delta_A: 0.05, delta_B: -0.05, delta_C: -0.05}
transient:
  run: {gamma_x: 1.0e4, gamma_y: 1.0e4, x0: [10.0, -1.0], t_final: 20.0}
  nu: [0.0, 0.01, 0.1, 0.5, 1.0, 1.5]
  gamma_scale: [0.1, 1.0, 10.0]
  tau: [0.0, 0.02]
  settling_fraction: 0.05
  activity_frequency: 10.0
