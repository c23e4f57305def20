# torque-encoder.yaml without its faults (load torques kept): false alarms
# over 1,000 runs of detectors calibrated on torque-encoder.yaml
# (`--calibration-scenario ../torque-encoder.yaml`).
# The torque structure at encoder-grade noise (variance 1e-6: about 1 mrad
# and 1 mrad/s), with the faults of Table 4 and the load torques of
# torque-paper.yaml. Unlike torque-low-noise.yaml, whose spec is the paper's
# B_d structure, the observers designed on this spec are decoupled from the
# torques.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 4
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]
faults: []
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
