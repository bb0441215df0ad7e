# The paper's gamma scenario closed loop over a grid: three risk budgets times two dispersions
# (the widths below, and twice them). Every cell flies the same episodes (common random numbers).
#   ccoc campaign paper_gamma_alpha_sweep --out runs/sweep
scenario: paper_gamma
episodes: 2000                  # per cell: 12000 in all
seed: 0
chunk_size: 50
dispersion:
  initial_state: {distribution: normal, std: [0.25, 0.25, 0.25, 0.0005, 0.0005, 0.0005]}
planner: {method: vp, allocation: joint, risk_mode: carry}
sweep: {alpha: [0.05, 0.1, 0.15], dispersion_scale: [1, 2]}
