# Training scenario of the puma560-robust detector: its family
# (../../robust/puma560-robust.yaml) with other faults, timing and seed.
spec: ../../../puma560.yaml
duration: 60.0
seed: 35
substeps: 1
noise_variance: [1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6,
                 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4]
faults:
  - {sensor: 3, shape: step, magnitude: -0.02, start: 12.0, end: 22.0}
  - {sensor: 8, shape: ramp, magnitude: 0.3, start: 38.0, end: 52.0, rise_time: 5.0}
disturbances:
  - {channel: 3, entry: torque, magnitude: 4.0, start: 26.0, end: 31.0}
family:
  payload: {mass: [0.0, 3.0], offset: [0.0, 0.0, 0.05]}
  link_mass_scale: [0.95, 1.05]
  disturbances:
    - {magnitude: [2.0, 8.0], either_sign: true}
