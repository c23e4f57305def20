# The observer printed in section 5 of the paper (after its GA), as given:
# F, T, L1 and J as printed (J is printed transposed, 2x4), G = L2 = I4.
# `uio-fdi check designs/paper-published.observer.yaml` measures how far it
# is from the conditions (16)-(23).
spec: manipulator-2dof.yaml
notes: "Published matrices of section 5; not designed by this toolkit."
F:
  - [0.5, 1.0, 0.0, 0.0]
  - [0.0, 0.5, 1.0, 0.0]
  - [0.0, 0.0, 0.5, 1.0]
  - [0.0, 0.0, 0.0, 0.5]
G:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
J:
  - [-0.002319, 0.029124]
  - [-0.001929, 0.024726]
  - [-0.002364, 0.026138]
  - [-0.0000247, 0.002324]
L1:
  - [1.0, 0.0, -1.9213, -2.8212]
  - [-0.9821, 1.0, 0.0, 0.5101]
  - [7.0128, -7.7824, 1.0, 0.0]
  - [0.0, -1.8205, 1.9277, 1.0]
L2:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 0.0]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
T:
  - [0.0, 0.0, 0.3491, 0.4612]
  - [0.0, 0.0, 0.3122, 0.3933]
  - [0.0, 0.0, 0.2012, 0.4016]
  - [0.0, 0.0, 0.0032, 0.0341]
