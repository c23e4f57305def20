# The torque structure (designs/manipulator-2dof-torque.yaml: the unknown
# input enters the joint accelerations) at the paper's noise: the four faults
# of Table 4, measurement noise of variance 0.01, and two load torques on the
# joints (our choice, as in torque-low-noise.yaml: a few percent of the PID's
# typical torque, timed away from the fault onsets).
spec: ../manipulator-2dof-torque.yaml
duration: 100.0
seed: 3
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15}
  - {sensor: 2, magnitude: 0.1, start: 35}
  - {sensor: 3, magnitude: 0.25, start: 70}
  - {sensor: 4, magnitude: 0.35, start: 75}
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
