# A held-out check for the torque structure's detectors: torque-paper-like
# (the torque spec, the paper's noise, four persistent sensor steps, two
# load torques) with fault sizes, signs, order, onsets and a seed that
# neither ../torque-paper.yaml nor ../training/torque-like.yaml use.
# Nothing is tuned or calibrated on it.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 2028
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 4, magnitude: -0.28, start: 18}
  - {sensor: 1, magnitude: 0.15, start: 40}
  - {sensor: 3, magnitude: 0.22, start: 63}
  - {sensor: 2, magnitude: -0.14, start: 86}
disturbances:
  - {channel: 1, magnitude: -1.5, start: 27, end: 33, entry: torque}
  - {channel: 2, magnitude: 2.0, start: 50, end: 57, entry: torque}
