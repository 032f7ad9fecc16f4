# ABS through a μ-jump from dry to wet asphalt at 1.2 s (μ* 1.170 → 0.801): the pressure that
# held the dry peak locks the wheel on the wet road unless the ABS releases in time.
name: abs_mu_jump_dry_wet
description: ABS stop from 25 m/s, dry asphalt turning wet at 1.2 s
duration_s: 5.0
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: dry_asphalt
  changes: [{at_s: 1.2, surface: wet_asphalt}]
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.8
  wheel_lock_s_max: 0.1
