# The paper's simulation (section 5): the four sensor faults of Table 4,
# measurement noise of variance 0.01 on every sensor, 100 s, and two
# disturbances on joints 1 and 2.
#
# ASSUMED: the paper's Table 5 (disturbance values) and Fig. 4 are missing
# from the text. The two disturbances below are our choice: of the same order
# as the faults (0.1-0.35), entering as B_d of eq. (30) does (an extra rate on
# joint angles q1 and q2), and timed so that neither overlaps a fault onset
# (15, 35, 70, 75 s): d1 before any fault, d2 between the f2 and f3 onsets.
# Table 4 gives only start times, so the faults last to the end of the run.
spec: ../manipulator-2dof.yaml
duration: 100.0
seed: 1
# The 2-DOF study's numbers were made with the disturbances sampled at
# each RK4 stage; the default, split, is exact at their edges.
edges: sampled
noise_variance: [0.01, 0.01, 0.01, 0.01]
faults_in_loop: true
faults:
  - {sensor: 1, magnitude: 0.2, start: 15, shape: step}    # f1: q1 encoder, 0.2 rad
  - {sensor: 2, magnitude: 0.1, start: 35, shape: step}    # f2: q2 encoder, 0.1 rad
  - {sensor: 3, magnitude: 0.25, start: 70, shape: step}   # f3: dq1 sensor, 0.25 rad/s
  - {sensor: 4, magnitude: 0.35, start: 75, shape: step}   # f4: dq2 sensor, 0.35 rad/s
disturbances:
  - {channel: 1, magnitude: 0.25, start: 5, end: 10, entry: state}   # assumed (Table 5 missing)
  - {channel: 2, magnitude: 0.2, start: 45, end: 55, entry: state}   # assumed (Table 5 missing)
