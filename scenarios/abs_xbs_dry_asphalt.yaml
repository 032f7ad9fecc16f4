# The slides' future work: a hybrid ABS driven by the switched adaptive XBS estimate
# (after Aguado-Rojas et al., IFAC AAC 2019), keeping the estimated XBS in a small positive
# band near the friction peak, on dry asphalt from 25 m/s.
name: abs_xbs_dry_asphalt
description: XBS-based hybrid ABS stop from 25 m/s on dry asphalt
duration_s: 4.0
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: dry_asphalt
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: xbs_hybrid
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.85
  wheel_lock_s_max: 0.05
