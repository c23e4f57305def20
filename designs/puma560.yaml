# The 6-DOF PUMA 560 of Armstrong, Khatib & Burdick (1986): its URDF is in
# robots/puma560-akb.urdf (see the citation there). State x = [q1..q6,
# dq1..dq6]; every state is measured (C = I12).
#
# analyze, design and check run on this spec; simulation needs the
# closed-form 2-DOF arm so far. The hybrid design at the default GA
# settings takes minutes here (12 states, 12 sensors).

robot:
  urdf: robots/puma560-akb.urdf
  gravity: [0, 0, -9.81]     # m/s^2 in the base frame (z up)
  # No friction: the paper tabulates friction at the motors, not in this
  # link-side form. fd / fs take one value per joint.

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
  # A smaller search than the 2-DOF default (32 x 60): each evaluation of
  # the hybrid method solves QP stages with 288 and 288 unknowns here.
  ga:
    population: 8
    generations: 10
    stall_generations: 5
