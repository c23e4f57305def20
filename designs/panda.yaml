# panda (7 joints) from robots/panda.urdf, written by `uio-fdi init`.
# State x = [q; dq] of its joints, every state measured:
#   panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7

robot:
  urdf: robots/panda.urdf
  tip: panda_hand
  # Joints off the chain, held where they are locked; their links are lumped
  # into the chain (a <mimic> joint follows the joint it mimics).
  lock: {panda_finger_joint1: 0}
  gravity: [0, 0, -9.81]   # m/s^2 in the base frame
  # No friction: URDF does not give it in this form. fd / fs take one value per joint.

# CHOSEN by init (w = 30 rad/s), per joint from the inertia it moves where
# the reference goes (kg m^2, or kg):
#   I_lo = the smallest 1 / (M^-1)_ii (the others free): [0.037337, 0.64343, 0.036106, 0.15618, 0.022922, 0.023818, 0.0061452]
#   I_hi = the largest M_ii (the others held):          [2.0937, 3.1759, 1.4773, 1.0303, 0.045099, 0.053348, 0.0066842]
# kp = w^2 I_lo, kd = 2 w sqrt(I_lo I_hi) (at most I_lo / (2 dt)),
# ki = kp w / 10 * I_lo / I_hi. The integral holds the arm against gravity;
# nothing feeds g(q) forward.
controller:
  kp: [33.603, 579.08, 32.495, 140.56, 20.63, 21.436, 5.5307]
  kd: [1.8668, 32.171, 1.8053, 7.8088, 1.1461, 1.1909, 0.30726]
  ki: [1.7977, 351.96, 2.3826, 63.918, 31.456, 28.712, 15.254]

# Every joint tracks q_d(t) = center + 0.3 sin(1 t) rad, about the rest pose.
reference:
  amplitude: 0.3
  omega: 1
  center: [0, 0, 0, -1.5708, 0, 1.8675, 0]

sampling:
  dt: 0.01                   # s
  discretization: euler

# The rest pose (the middle of each joint's range in the URDF, 0 where it
# states none), and the gravity torques there (N m, or N):
#   [-1.3009e-17, -29.747, -1.3009e-17, 22.441, 0.64585, 2.6977, -0.005835]
linearization:
  q: [0, 0, 0, -1.5708, 0, 1.8675, 0]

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
