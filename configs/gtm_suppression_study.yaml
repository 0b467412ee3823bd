# The verdict study of docs/flutter_suppression.md: the Figs. 12-14 runs, run (c) under each
# reading of the paper's Gamma_x units (suppression.runs.readings) and a transient map of run (c)
# over Gamma_x scale x nu_x with the Eq. (33) limits on.  Every run at the step set by the loop's
# fastest rate (the adaptive gains' oscillation) and checked at half that step; runs a converged
# result would need more than resources.max_simulation_steps for are listed as not run.
# `ocmsweep flutter-suppression configs/gtm_suppression_study.yaml --simulate`: 10-30 minutes.
name: gtm_suppression_study
model:
  builtin: gtm_like
  parameters: {mach: 0.78, altitude_ft: 25000, fuel_fraction: 0.8, n_modes: 10, calibration: paper}
plant:
  builtin: gtm_like
  parameters: {mach: 0.80, altitude_ft: 25000, fuel_fraction: 0.8, n_modes: 10, calibration: paper}
  perturbation: {delta_A: 0.005, delta_B: -0.005}
suppression:
  reference_mach: 0.70
  weights: {rho: 0.5}
  nu_x: {log: [0.1, 1000.0], num: 41}
  runs: {t_final: 30.0, amplitude_deg: 2.0, width: 3.0, t_start: 2.0, nu_x: 35.0,
         gamma_x_int: 0.00035, gamma_x_elastic: 0.0021, normalise: true, limits: true,
         readings: [deflection_ft, modal_si, modal_slug_ft, gamma_deg],
         map: {gamma_scale: [0.01, 0.1, 1.0, 10.0], nu_x: [10.0, 35.0, 350.0, 3500.0]}}
resources: {max_simulation_steps: 3000000}
