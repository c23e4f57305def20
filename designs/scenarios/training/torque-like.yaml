# A training scenario for the torque structure: torque-paper-like (the torque
# spec, the paper's noise, four persistent sensor steps and two load torques)
# with other fault sizes, signs, order and onset times, other load torques and
# another seed. Detector settings for the torque structure are tuned on this,
# never on ../torque-paper.yaml.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 4242
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 3, magnitude: -0.3, start: 14}
  - {sensor: 2, magnitude: 0.12, start: 33}
  - {sensor: 1, magnitude: -0.18, start: 58}
  - {sensor: 4, magnitude: 0.3, start: 82}
disturbances:
  - {channel: 2, magnitude: -1.5, start: 22, end: 28, entry: torque}
  - {channel: 1, magnitude: 2.5, start: 44, end: 51, entry: torque}
