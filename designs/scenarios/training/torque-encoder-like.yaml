# A training scenario for the torque structure at encoder noise (variance
# 1e-6): torque-encoder-like, with other fault sizes, signs, order, onsets,
# load torques and seed. The encoder-noise detector's settings are chosen
# on this, never on ../torque-encoder.yaml.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 31337
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]
faults:
  - {sensor: 4, magnitude: -0.3, start: 13}
  - {sensor: 1, magnitude: -0.15, start: 31}
  - {sensor: 3, magnitude: 0.2, start: 58}
  - {sensor: 2, magnitude: 0.12, start: 64}
disturbances:
  - {channel: 2, magnitude: -1.5, start: 20, end: 26, entry: torque}
  - {channel: 1, magnitude: 2.5, start: 40, end: 48, entry: torque}
