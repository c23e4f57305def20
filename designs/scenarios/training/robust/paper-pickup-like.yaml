# Training scenario for the payload pickup: ../../robust/paper-pickup.yaml
# with the pickup at 40 s (p x 1.25) and other faults and seed.
spec: ../../../manipulator-2dof.yaml
duration: 100.0
seed: 32
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 4, magnitude: 0.3, start: 20, shape: step}
  - {sensor: 2, magnitude: 0.12, start: 60, shape: step}
  - {sensor: 3, magnitude: -0.28, start: 85, shape: step}
disturbances:
  - {channel: 2, magnitude: 0.3, start: 8, end: 13, entry: state}
  - {channel: 1, magnitude: -0.2, start: 70, end: 76, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
changes:
  - {at: 40, truth_scale: {p: 1.25}}
