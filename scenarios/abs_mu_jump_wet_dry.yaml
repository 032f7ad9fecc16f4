# ABS through a μ-jump from wet to dry asphalt at 1.5 s (μ* 0.801 → 1.170): the ABS must find
# the higher peak, or it brakes at the wet level on the dry road and loses distance.
name: abs_mu_jump_wet_dry
description: ABS stop from 25 m/s, wet asphalt turning dry at 1.5 s
duration_s: 5.0
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: wet_asphalt
  changes: [{at_s: 1.5, surface: dry_asphalt}]
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.8
  wheel_lock_s_max: 0.1
