# The 6-DOF PUMA 560 of Armstrong, Khatib & Burdick (1986): its URDF is in
# robots/puma560-akb.urdf (see the citation there). State x = [q1..q6,
# dq1..dq6]; every state is measured (C = I12).
#
# Every command runs on this spec; scenarios/plants/puma560.yaml simulates it.
# The hybrid design at the default GA settings (32 x 60) takes 12-16 s
# on 2 cores here (12 states, 12 sensors); this spec's smaller search below
# takes 0.4 s.

robot:
  urdf: robots/puma560-akb.urdf
  gravity: [0, 0, -9.81]     # m/s^2 in the base frame (z up)
  # No friction: the paper tabulates friction at the motors, not in this
  # link-side form. fd / fs take one value per joint.

# CHOSEN: joint PIDs placed for a critically damped 15 rad/s loop on the
# diagonal of M(q) at the zero pose (2.99, 2.58, 0.316, 1.7e-3, 6.4e-4,
# 4e-5 kg m^2): kp = 225 M, kd = 30 M, ki = 2 kp. The integral holds the arm
# against gravity; nothing feeds g(q) forward.
controller:
  kp: [673, 582, 71.0, 0.383, 0.144, 0.009]
  kd: [89.7, 77.5, 9.47, 0.051, 0.0192, 0.0012]
  ki: [1346, 1164, 142, 0.766, 0.288, 0.018]

# Every joint tracks q_d(t) = 0.5 sin(1 t) rad.
reference:
  amplitude: 0.5
  omega: 1.0

# The EKF baseline (evaluate --ekf): one RK4 substep per sample. Without
# Coulomb friction the arm's model is not stiff (the 2-DOF default of 8
# substeps is for its smoothed Coulomb term), and each substep costs a
# complex-step Jacobian of the 12-state model. Process noise: the default,
# 1e-6 per sample on each angle and 1e-3 on each rate.
ekf:
  substeps: 1

sampling:
  dt: 0.01                   # s
  discretization: euler

linearization:
  q: [0, -0.5, 0.8, 0, 0.6, 0]   # rad; held by the gravity torques g(q)

structure:
  # One fault per sensor (Df = I12, Bf = 0), and one disturbance per joint
  # entering its angle as the paper's B_d does for the 2-DOF arm.
  Bf: [[0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0],
       [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0],
       [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0],
       [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0], [0,0,0,0,0,0,0,0,0,0,0,0]]
  Df: [[1,0,0,0,0,0,0,0,0,0,0,0], [0,1,0,0,0,0,0,0,0,0,0,0], [0,0,1,0,0,0,0,0,0,0,0,0],
       [0,0,0,1,0,0,0,0,0,0,0,0], [0,0,0,0,1,0,0,0,0,0,0,0], [0,0,0,0,0,1,0,0,0,0,0,0],
       [0,0,0,0,0,0,1,0,0,0,0,0], [0,0,0,0,0,0,0,1,0,0,0,0], [0,0,0,0,0,0,0,0,1,0,0,0],
       [0,0,0,0,0,0,0,0,0,1,0,0], [0,0,0,0,0,0,0,0,0,0,1,0], [0,0,0,0,0,0,0,0,0,0,0,1]]
  Bd: [[1,0,0,0,0,0], [0,1,0,0,0,0], [0,0,1,0,0,0], [0,0,0,1,0,0], [0,0,0,0,1,0], [0,0,0,0,0,1],
       [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0]]
  Dd: [[0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0],
       [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0], [0,0,0,0,0,0]]

design:
  # A smaller search than the 2-DOF default (32 x 60), so that report's
  # quick study of this arm stays quick: each evaluation of the hybrid
  # method solves QP stages with 288 and 288 unknowns here.
  ga:
    population: 8
    generations: 10
    stall_generations: 5
