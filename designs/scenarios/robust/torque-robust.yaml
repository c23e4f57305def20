# The torque structure (B_d = [0; I]: load torques, payload, friction error
# enter the joint accelerations) as a family: the paper-robust family's
# robots (p x 0.8-1.2, fd and fs x 0.5-1.5) under load torques of 0.5-2.5
# N m of either sign, for 3-8 s. What designs/detectors/torque-robust.detector.yaml
# is calibrated on. The faults are Table 4's.
spec: ../../manipulator-2dof-torque.yaml
duration: 100.0
seed: 24
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15}
  - {sensor: 2, magnitude: 0.1, start: 35}
  - {sensor: 3, magnitude: 0.25, start: 70}
  - {sensor: 4, magnitude: 0.35, start: 75}
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  disturbances:
    - {magnitude: [0.5, 2.5], either_sign: true, start: [3, 9], duration: [3, 8]}
    - {magnitude: [0.5, 2.5], either_sign: true, start: [40, 55], duration: [3, 8]}
