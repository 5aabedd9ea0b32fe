# The swarm-size study (the thesis, large swarms): 25 to 400 agents of large-swarm.yaml,
# with its 15 m detection range and without a range limit (null: every agent sees all).
# Without a range the far agents' attraction squeezes the centre: collisions and a small
# d_min there (centre_dmin); with the range the swarm stays locally spaced.
mission: large-swarm
vary:
  swarm.agents: [25, 50, 100, 200, 400]
  observation.range: [null, 15.0]
seeds: {count: 5, root: 2024}
set: {sim.duration: 60.0}
collect: [collided, pairs_below_3m, min_dmin, centre_dmin, torn_apart]
