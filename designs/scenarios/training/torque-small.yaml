# A second training scenario for the torque structure: the smallest faults
# of interest at the paper's noise (q steps of one noise σ, rate steps of
# two), with its own seed, order and timing. The detector settings for the
# torque structure are chosen on this and ./torque-like.yaml, never on
# ../torque-paper.yaml or ../checks/torque-like-holdout.yaml.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 999
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 2, magnitude: -0.1, start: 12}
  - {sensor: 4, magnitude: 0.2, start: 36}
  - {sensor: 1, magnitude: 0.1, start: 61}
  - {sensor: 3, magnitude: -0.2, start: 84}
disturbances:
  - {channel: 1, magnitude: 1.5, start: 20, end: 27, entry: torque}
  - {channel: 2, magnitude: -2.0, start: 45, end: 52, entry: torque}
