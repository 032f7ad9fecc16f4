# ABS stop on dry cobblestone: a broad friction peak at large slip (κ* = 0.40, μ* = 1.00);
# ideal deceleration 8.57 m/s², 2.6 s ideal from 25 to 3 m/s.
name: abs_dry_cobblestone
description: ABS stop from 25 m/s on dry cobblestone
duration_s: 4.5
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: dry_cobblestone
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.85
  wheel_lock_s_max: 0.05
