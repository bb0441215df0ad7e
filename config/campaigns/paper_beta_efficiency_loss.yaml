# Thrusters delivering 10% less than modelled from step 1 of every episode (issue 27), VP and
# sampled, the model check reporting or widening, on the same dispersed beta episodes.
#   ccoc campaign paper_beta_efficiency_loss --out runs/efficiency --workers 2
# The check carries its evidence over lives of 50 episodes (one chunk each), as a node's does
# until ~/reset: with model_check_life 1 every episode is checked afresh and widen has at most
# four faulty transitions to learn from.
scenario: paper_beta
episodes: 1000                  # per cell
seed: 0
chunk_size: 50
model_check_life: 50
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
fault: {efficiency: 0.9, step: 1}
planner: {allocation: joint, risk_mode: carry, confidence: 0.999999, samples: 20000}
sweep: {method: [vp, sampled], on_model_rejected: [report, widen]}
