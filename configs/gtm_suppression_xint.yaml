# Run (c) adapting at x_int only (the elastic entries of Gamma_x zero), otherwise as
# configs/gtm_suppression.yaml; `ocmsweep flutter-suppression configs/gtm_suppression_xint.yaml --simulate`.
name: gtm_suppression_xint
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
         gamma_x_int: 0.00035, gamma_x_elastic: 0.0, normalise: true, limits: true}
resources: {max_simulation_steps: 3000000}
