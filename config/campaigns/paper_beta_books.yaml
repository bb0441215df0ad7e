# Re-plans that fail, and the books that still bound the closed loop (issue 25): the sampled
# method with 400 fresh draws per plan, too few to certify the budget left after the first
# steps in some episodes, so those fly the previous plan's inputs. Each such step books a
# bound on its input at the state it is flown from (fresh draws; doc/how-it-works.md), and
# summary.md sets the violation rate next to the books' bound E[B] + E[T] beta.
#   ccoc campaign paper_beta_books --out runs/books
scenario: paper_beta
episodes: 10000
seed: 0
chunk_size: 100
dispersion:
  initial_state: {distribution: uniform, half_width: [0.5, 0.5, 0.5, 0.001, 0.001, 0.001]}
planner: {method: sampled, allocation: joint, risk_mode: carry, confidence: 0.999999,
          samples: 400}
