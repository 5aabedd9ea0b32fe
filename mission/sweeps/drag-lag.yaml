# The drag study under thrust lag (the thesis, heavier vehicle dynamics): the 27-agent
# lattice of no-goal-spherical.yaml with a first-order thrust lag; for each lag, how much
# drag D keeps the swarm from oscillating once it has settled (oscillation: the spread of
# the mean nearest-neighbour distance over the second half of the run).
mission: no-goal-spherical
vary:
  controller.drag: [0.0, 0.05, 0.1, 0.2, 0.4]
  sim.lag: [0.0, 0.1, 0.2, 0.4]
seeds: {count: 5, root: 2024}
set: {sim.duration: 120.0}
collect: [oscillation, min_dmin, collided, mean_davgmin]
