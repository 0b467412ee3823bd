# Exact stability boundary of Eq. (29) in the (delta_A, delta_B) plane at nu = 1 (issue 23):
# region over a 9 x 9 grid of plants (delta_C = -0.05), plus the boundary as curves traced
# by continuation of the imaginary-axis crossing (every point |max Re eig(A_cl_inf)| <= 1e-10).
name: two_state_delta_plane
description: "Eq. (29), delta_A in [0, 0.2] x delta_B in [-0.2, 0], delta_C = -0.05, nu = 1"
model:
  A: [[1, 2], [1, 0.5]]
  B: [[1], [0]]
  C: [[0, 1]]
plant:
  perturbation: {delta_C: -0.05}
sweep:
  diagonal: true
  nu_x: [0.5, 1.0]
  delta_A: {linear: [0.0, 0.2], num: 9}
  delta_B: {linear: [-0.2, 0.0], num: 9}
delta_boundary: {nu: 1.0}
