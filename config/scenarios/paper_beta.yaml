# Priore & Oishi, "Chance Constrained Stochastic Optimal Control for Linear Systems with a Time
# Varying Random Control Matrix", Section IV-B: under-performing actuators.
# CWH rendezvous, impulsive delta-v, beta multipliers on whole columns of B(k).
name: paper_beta
dynamics:
  model: cwh
  gravitational_constant: 6.673e-11   # m^3/(kg s^2): mu = G M as the authors ran it
  central_mass: 5.9472e+24            # kg (mu = 3.9686e14, not the standard 3.986e14)
  radius: 42164000.0       # R0, m
  period: 60.0             # T, s
  input: impulsive         # B = Phi(T) [0; I]: entries 59.9998, 0.2619, 59.9992, 0.0087, 1
horizon: 5
initial_state: [11.0, -4.0, 6.0, 0.0, 0.0, 0.0]   # m, m/s (not printed in the paper)
inputs:
  box:
    lower: [-0.1, -0.1, -0.1]   # m/s per step
    upper: [0.1, 0.1, 0.1]
random_model:
  type: column_multipliers
  rows: [0, 1, 2, 3, 4, 5]  # the whole column
  distribution: {family: beta, a: 152.0, b: 8.0}   # mean 0.95, variance 2.95031e-4
targets:
  # Line-of-sight cone |y| <= x/2, |z| <= x/2 and x <= 10 for steps 1-4.
  # The paper's text prints the cone coefficient as 1, but its tables were produced with 2
  # (with 1 the costs come out near 0.71e-3 and match nothing published).
  - steps: [1, 2, 3, 4]
    G: [[-1, 0, 2, 0, 0, 0],
        [-1, 2, 0, 0, 0, 0],
        [-1, 0, -2, 0, 0, 0],
        [-1, -2, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0]]
    h: [0, 0, 0, 0, 10]
  # Docking box at step 5: x in [0, 2], |y|, |z| <= 0.5, |velocity| <= 0.1 (G_N = I6 kron [1; -1]).
  - steps: [5]
    box:
      lower: [0.0, -0.5, -0.5, -0.1, -0.1, -0.1]
      upper: [2.0, 0.5, 0.5, 0.1, 0.1, 0.1]
alpha: 0.15
bound: vp
cost: quadratic            # U^T U
acs:
  tolerance: 1.0e-6        # ||U - U_prev|| stopping test of the authors (beta case)
  max_iterations: 50
scenario_approach:
  delta: 1.0e-8
