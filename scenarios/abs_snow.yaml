# ABS stop on snow, from 12 m/s: ideal deceleration 0.190 * 3000 / 350 = 1.63 m/s², 5.5 s ideal
# from 12 to 3 m/s. The friction peak is sharp (κ* = 0.06) and low: the hardest road for
# acceleration-threshold ABS.
name: abs_snow
description: ABS stop from 12 m/s on snow
duration_s: 9.0
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 12.0}
road:
  surface: snow
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.8
  wheel_lock_s_max: 0.1
