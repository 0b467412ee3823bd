# Goland wing (clamped, uniform; Goland 1945, data in docs/ase_model.md Sec. 5): flutter and divergence speed at sea level.
# Published flutter 137.2 m/s at 70.7 rad/s; strip-theory codes give 135-141 m/s, 69-71 rad/s.
# Sea-level density (1.225 kg/m^3) is the one behind the strip-theory numbers (docs/ase_model.md).
name: goland
model:
  builtin: wing
  parameters:
    wing: {preset: goland}
    speed: 100.0
    density: 1.225
    n_modes: 6
flutter:
  density: 1.225
  speed: {linear: [50.0, 300.0], num: 60}
