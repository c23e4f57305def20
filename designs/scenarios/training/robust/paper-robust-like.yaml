# Training scenario of the paper-robust detector: its family (../../robust/
# paper-robust.yaml) with other fault sizes, onsets and order, other
# disturbance timing and another seed. Settings are tuned on this, never on
# the shipped robust scenarios.
spec: ../../../manipulator-2dof.yaml
duration: 100.0
seed: 31
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 2, magnitude: -0.12, start: 13, shape: step}
  - {sensor: 1, magnitude: 0.18, start: 40, shape: step}
  - {sensor: 4, magnitude: -0.3, start: 63, shape: step}
  - {sensor: 3, magnitude: 0.28, start: 86, shape: step}
disturbances:
  - {channel: 2, magnitude: -0.2, start: 20, end: 27, entry: state}
  - {channel: 1, magnitude: 0.3, start: 47, end: 53, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  disturbances:
    - {magnitude: [0.1, 0.5], either_sign: true, start: [18, 30], duration: [3, 8]}
    - {magnitude: [0.1, 0.5], either_sign: true, start: [45, 55], duration: [3, 8]}
