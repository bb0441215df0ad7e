# Where the model is really wrong (issue 26): the beta case with the chief on an eccentric
# (e = 0.05), inclined LEO orbit with J2, planned with CWH about a circular orbit. The cwh cell
# is the planner's own world; the basilisk cell the same episodes on the orbit flown.
#   ccoc campaign leo_eccentric_plants --out runs/leo
scenario: leo_beta_eccentric
episodes: 1000                  # per cell
seed: 0
chunk_size: 50
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
planner: {method: vp, allocation: joint, risk_mode: carry}
sweep: {plant: [cwh, basilisk]}
