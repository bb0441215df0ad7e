# The paper's beta case (under-performing actuators, beta multipliers on whole columns of B(k))
# flown where the CWH model is really wrong: a chief on an eccentric, inclined low Earth orbit
# with J2. The planner still plans with CWH about a circular orbit of radius a; the Basilisk
# plant (plant: basilisk) flies the orbit below. Over one 300 s episode CWH and the nonlinear
# truth part by about 0.3 m (the docking box is +-0.5 m wide); doc/results.md.
name: leo_beta_eccentric
dynamics:
  model: cwh
  mu: 3.986004418e+14      # m^3/s^2, Earth
  radius: 7000000.0        # semi-major axis a, m (CWH: circular at a, n = 1.078e-3 rad/s)
  eccentricity: 0.05       # perigee 6650 km, apogee 7350 km; the chief starts at perigee
  inclination: 30.0        # deg
  j2: 1.08262668e-3        # Earth's J2 (the pole is the inertial z axis)
  equatorial_radius: 6378136.3   # m
  period: 60.0             # T, s
  input: impulsive
horizon: 5
initial_state: [11.0, -4.0, 6.0, 0.0, 0.0, 0.0]   # m, m/s
inputs:
  box:
    lower: [-0.1, -0.1, -0.1]   # m/s per step
    upper: [0.1, 0.1, 0.1]
random_model:
  type: column_multipliers
  rows: [0, 1, 2, 3, 4, 5]  # the whole column: a delta-v scaled per axis
  distribution: {family: beta, a: 152.0, b: 8.0}   # mean 0.95, variance 2.95031e-4
targets:
  # Line-of-sight cone |y| <= x/2, |z| <= x/2 and x <= 10 for steps 1-4 (as paper_beta).
  - steps: [1, 2, 3, 4]
    G: [[-1, 0, 2, 0, 0, 0],
        [-1, 2, 0, 0, 0, 0],
        [-1, 0, -2, 0, 0, 0],
        [-1, -2, 0, 0, 0, 0],
        [1, 0, 0, 0, 0, 0]]
    h: [0, 0, 0, 0, 10]
  # Docking box at step 5: x in [0, 2], |y|, |z| <= 0.5, |velocity| <= 0.1.
  - steps: [5]
    box:
      lower: [0.0, -0.5, -0.5, -0.1, -0.1, -0.1]
      upper: [2.0, 0.5, 0.5, 0.1, 0.1, 0.1]
alpha: 0.15
bound: vp
cost: quadratic
acs:
  tolerance: 1.0e-6
  max_iterations: 50
