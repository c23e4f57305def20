# ur5 (6 joints) from robots/ur5.urdf, written by `uio-fdi init`.
# State x = [q; dq] of its joints, every state measured:
#   shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint

robot:
  urdf: robots/ur5.urdf
  gravity: [0, 0, -9.81]   # m/s^2 in the base frame
  # No friction: URDF does not give it in this form. fd / fs take one value per joint.

# CHOSEN by init (w = 30 rad/s), per joint from the inertia it moves where
# the reference goes (kg m^2, or kg):
#   I_lo = the smallest 1 / (M^-1)_ii (the others free): [3.4785, 0.99267, 0.15894, 0.13364, 0.23602, 0.015919]
#   I_hi = the largest M_ii (the others held):          [4.3766, 3.9745, 0.84107, 0.24129, 0.25324, 0.017136]
# kp = w^2 I_lo, kd = 2 w sqrt(I_lo I_hi) (at most I_lo / (2 dt)),
# ki = kp w / 10 * I_lo / I_hi. The integral holds the arm against gravity;
# nothing feeds g(q) forward.
controller:
  kp: [3130.7, 893.41, 143.05, 120.28, 212.42, 14.327]
  kd: [173.93, 49.634, 7.9471, 6.6822, 11.801, 0.79594]
  ki: [7464.8, 669.42, 81.098, 199.85, 593.91, 39.926]

# Every joint tracks q_d(t) = center + 0.3 sin(1 t) rad, about the rest pose.
reference:
  amplitude: 0.3
  omega: 1
  center: [0, 0, 0, 0, 0, 0]

sampling:
  dt: 0.01                   # s
  discretization: euler

# The rest pose (the middle of each joint's range in the URDF, 0 where it
# states none), and the gravity torques there (N m, or N):
#   [-3.2312e-27, -59.171, -15.684, -1.7086e-12, 0, 0]
linearization:
  q: [0, 0, 0, 0, 0, 0]

structure:
  faults: sensors
  disturbances: joint_torques

ekf:
  substeps: 1                # no Coulomb term: the model is not stiff

# A smaller GA search than the default (32 x 60), so that a first design is quick.
design:
  ga:
    population: 8
    generations: 10
    stall_generations: 5
