# The paper's beta scenario flown closed loop from dispersed initial states.
#   ccoc campaign paper_beta_dispersed --out runs/campaign
scenario: paper_beta            # shipped name or path (relative to this file)
episodes: 10000                 # per cell
seed: 0                         # episode e draws from SeedSequence(seed, spawn_key=(e, ...))
chunk_size: 50                  # episodes per chunk: the unit of work, saving and resuming
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
  # or {distribution: normal, std: [0.25, 0.25, 0.25, 0.0005, 0.0005, 0.0005]}
planner: {method: vp, allocation: joint, risk_mode: carry}
# sweep: {alpha: [0.05, 0.1, 0.15]}   # optional: a grid of cells over planner settings
