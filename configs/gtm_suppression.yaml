# Sections IV.B-V on the built-in gtm_like model, calibrated to the paper (calibration: paper,
# docs/ase_model.md §4: flutter Mach 0.790, unstable pair 0.184 ± 39.70j at Mach 0.80):
# controller at Mach 0.78, true plant at Mach 0.80 (above the flutter boundary) with
# delta_A = 0.005, delta_B = -0.005, reference model at Mach 0.70, LTR rho = 0.5, only K_x
# adapted on x_int and the elastic positions (Eqs. 49-50).
# `ocmsweep flutter-suppression configs/gtm_suppression.yaml --simulate` also runs the three
# cases of Figs. 12-14 (suppression.runs; each run at a step resolving the adaptive gains'
# oscillation and checked against twice that step; under a minute on 2 cores) and writes
# their figures.
name: gtm_suppression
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
         gamma_x_int: 0.00035, gamma_x_elastic: 0.0021, normalise: true, limits: true}
