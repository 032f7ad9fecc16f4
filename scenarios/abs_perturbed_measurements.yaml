# The slides' "simulation with perturbed measurements": the default ABS stop with a worse
# encoder (eccentricity 4 mrad, tilt 1.5 mrad, 4x the pitch error, both edges with a 5 %
# duty-cycle error) and noisier sensors, so that z1 = R·α̂ − v̇_x is visibly perturbed. As in
# the slides, the ABS brakes on the true signals while the XBS observers run on the perturbed
# estimates; braking starts at 1.5 s so the compensation has learned for ~20 revolutions.
# (With the five-phase ABS on these estimates, z1 noise of ±30 m/s² reaches its ε thresholds:
# `--set controller.signals=estimated` shows it.)
name: abs_perturbed_measurements
description: ABS stop from 25 m/s on dry asphalt with larger encoder errors and sensor noise
duration_s: 5.5
seed: 1
rig:
  preset: tudelft
  drum: {mode: inertial, equivalent_mass_kg: 350, initial_speed_mps: 25.0}
  encoder:
    edges: both
    harmonics_rad: [[1, 4.0e-3, 0.3], [2, 1.5e-3, 1.1]]
    pitch_error_std_rad: 2.0e-4
    pulse_width_error: 0.05
  sensors: {pressure_noise_std_bar: 0.5, drum_speed_noise_std_mps: 0.05}
road:
  surface: dry_asphalt
braking: {start_s: 1.5, stop_speed_mps: 3.0}
controller:
  type: five_phase
  signals: true
transport: {kind: inproc}
checks:
  efficiency_min: 0.8
  wheel_lock_s_max: 0.1
