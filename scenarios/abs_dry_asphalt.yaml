# The default scenario (DESIGN §6): an ABS stop from 25 m/s on dry asphalt with the five-phase
# hybrid ABS on the ECU's estimates. Ideal stop (peak friction μ* = 1.170 throughout):
# (25 - 3) m/s at 1.170 * 3000 / 350 = 10.0 m/s² takes 2.2 s; an ABS at 85 % needs ≈ 2.6 s.
name: abs_dry_asphalt
description: ABS stop from 25 m/s on dry asphalt
duration_s: 4.0                 # simulated time limit; the run also ends below braking.stop_speed_mps
seed: 1
rig:
  preset: tudelft               # every other rig value comes from the preset (docs/scenarios.md)
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
road:
  surface: dry_asphalt
braking: {start_s: 0.2, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: estimated
  rate_hz: 1000
transport: {kind: inproc}
faults: []
checks:
  efficiency_min: 0.85
  wheel_lock_s_max: 0.05
