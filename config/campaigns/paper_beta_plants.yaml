# The same dispersed beta episodes flown on the planner's own model (cwh) and on Basilisk
# (chief and deputy integrated about the central body, the same draws of B(k)), with VP and
# with sample-certified plans (issue 26): four cells, common random numbers.
#   ccoc campaign paper_beta_plants --out runs/plants
scenario: paper_beta
episodes: 1000                  # per cell
seed: 0
chunk_size: 50
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
planner: {allocation: joint, risk_mode: carry, confidence: 0.999999, samples: 20000}
sweep: {method: [vp, sampled], plant: [cwh, basilisk]}
