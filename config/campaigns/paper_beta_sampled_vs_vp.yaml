# Sample-certified plans against VP plans on the same dispersed beta episodes (same seeds:
# every cell flies the same initial states and the same B(k)).
#   ccoc campaign paper_beta_sampled_vs_vp --out runs/sampled
scenario: paper_beta
episodes: 10000                 # per cell
seed: 0
chunk_size: 50
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
planner: {allocation: joint, risk_mode: carry, confidence: 0.999999, samples: 20000}
sweep: {method: [vp, sampled]}
