# Thrusters delivering 10% less than modelled from step 1 of every episode (issue 27), VP and
# sampled, the model check reporting or widening, on the same dispersed beta episodes.
#   ccoc campaign paper_beta_efficiency_loss --out runs/efficiency --workers 2
# A campaign checks every episode afresh (episodes stay independent of their order), so widen
# has at most four faulty transitions to learn from and rarely enough: node lives, where the
# check carries from episode to episode, are `ccoc bench --only widen`.
scenario: paper_beta
episodes: 1000                  # per cell
seed: 0
chunk_size: 50
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
fault: {efficiency: 0.9, step: 1}
planner: {allocation: joint, risk_mode: carry, confidence: 0.999999, samples: 20000}
sweep: {method: [vp, sampled], on_model_rejected: [report, widen]}
