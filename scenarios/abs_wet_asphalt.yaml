# ABS stop on wet asphalt: ideal deceleration 0.801 * 3000 / 350 = 6.87 m/s², 3.2 s ideal
# from 25 to 3 m/s.
name: abs_wet_asphalt
description: ABS stop from 25 m/s on wet asphalt
duration_s: 5.0
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: wet_asphalt
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
transport: {kind: inproc}
checks:
  efficiency_min: 0.85
  wheel_lock_s_max: 0.05
