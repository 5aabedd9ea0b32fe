# No goal, planar response (spec section 7): 25 agents start on a flat 5x5 grid 6 m apart
# and settle into a crystal-like disc at a common altitude that stays nearly still.
# A little observation noise breaks the perfect symmetry of the grid start.
name: no-goal-planar
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 120.0
  seed: 2
