# Realistic encoders (noise variance 1e-6: about 1 mrad / 1 mrad/s) and load
# torques on the joints instead of the B_d rate disturbances. A torque enters
# through B, not through B_d, so an observer that decouples B_d is not
# decoupled from these: this scenario shows what that costs. The same
# faults and torques on the torque structure, whose observers are decoupled
# from them, are torque-encoder.yaml.
# The faults are those of Table 4; the torques (N m) are our choice, a few
# percent of the PID's typical torque, timed away from the fault onsets.
spec: ../manipulator-2dof.yaml
duration: 100.0
seed: 2
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]
faults:
  - {sensor: 1, magnitude: 0.2, start: 15}
  - {sensor: 2, magnitude: 0.1, start: 35}
  - {sensor: 3, magnitude: 0.25, start: 70}
  - {sensor: 4, magnitude: 0.35, start: 75}
disturbances:
  - {channel: 1, magnitude: 2.0, start: 5, end: 10, entry: torque}
  - {channel: 2, magnitude: 1.0, start: 45, end: 55, entry: torque}
