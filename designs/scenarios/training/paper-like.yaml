# A training scenario: paper-like (the paper's structure, noise and kind of
# faults and disturbances) with other fault sizes, onset times, disturbance
# timing and seed. Detector settings are tuned on this, never on ../paper.yaml,
# so that the results on paper.yaml are measured on runs nothing was
# tuned on.
spec: ../../manipulator-2dof.yaml
duration: 100.0
seed: 777
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 2, magnitude: -0.12, start: 12}
  - {sensor: 1, magnitude: 0.18, start: 38}
  - {sensor: 4, magnitude: -0.3, start: 62}
  - {sensor: 3, magnitude: 0.28, start: 85}
disturbances:
  - {channel: 2, magnitude: -0.2, start: 20, end: 27, entry: state}
  - {channel: 1, magnitude: 0.3, start: 47, end: 53, entry: state}
