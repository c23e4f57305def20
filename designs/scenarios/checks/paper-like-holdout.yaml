# A held-out check: paper-like (the paper's structure, noise and kind of
# faults and disturbances) with fault sizes, onset times and order,
# disturbance timing and seed of its own. Nothing is tuned or calibrated
# on it: the shipped detector (designs/detectors/paper.detector.yaml,
# calibrated on ../paper.yaml) is evaluated on it as it is, to see whether
# its figures on the paper scenario hold on other fault sizes and timings.
spec: ../../manipulator-2dof.yaml
duration: 100.0
seed: 2027
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 3, magnitude: -0.27, start: 14}
  - {sensor: 1, magnitude: 0.22, start: 33}
  - {sensor: 4, magnitude: 0.32, start: 57}
  - {sensor: 2, magnitude: -0.11, start: 80}
disturbances:
  - {channel: 2, magnitude: 0.22, start: 22, end: 28, entry: state}
  - {channel: 1, magnitude: -0.25, start: 44, end: 50, entry: state}
