# other-trajectory.yaml without its faults (disturbances kept): its false-alarm rate
# over many runs, for detectors calibrated on another scenario
# (`--calibration-scenario ../torque-paper.yaml`).
# Another reference than the spec's 1.5 sin(1.75 t), on which nothing was
# calibrated or tuned: 0.8 sin(3 t), faster and smaller. Otherwise as
# torque-paper.yaml.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 6
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
reference: {amplitude: 0.8, omega: 3.0}
faults: []
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
