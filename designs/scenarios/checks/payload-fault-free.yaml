# payload.yaml without its faults (disturbances kept): its false-alarm rate
# over many runs, for detectors calibrated on another scenario
# (`--calibration-scenario ../torque-paper.yaml`).
# Model error: the true robot carries a payload (p1..p3 20 % larger than the
# spec's) and its Coulomb friction is 50 % larger. The observers and the EKF
# keep the spec's model. Otherwise as torque-paper.yaml.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 5
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
truth_scale: {p: 1.2, fs: 1.5}
faults: []
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
