# Training scenario of the torque-robust detector: its family
# (../../robust/torque-robust.yaml) with other faults, timing and seed.
spec: ../../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 34
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 3, magnitude: -0.3, start: 14}
  - {sensor: 2, magnitude: 0.12, start: 33}
  - {sensor: 1, magnitude: -0.18, start: 58}
  - {sensor: 4, magnitude: 0.3, start: 82}
disturbances:
  - {channel: 2, magnitude: -1.5, start: 22, end: 28, entry: torque}
  - {channel: 1, magnitude: 2.5, start: 44, end: 51, entry: torque}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  disturbances:
    - {magnitude: [0.5, 2.5], either_sign: true, start: [18, 26], duration: [3, 8]}
    - {magnitude: [0.5, 2.5], either_sign: true, start: [40, 50], duration: [3, 8]}
