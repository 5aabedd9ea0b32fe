# A large swarm (spec section 7): 200 agents (8x5x5 grid, spherical response) that see
# neighbours within 15 m only. The range limit makes a big swarm safer: far agents no
# longer squeeze the centre. Inside this dense ball every agent sees dozens of neighbours,
# so the default S_att 2.7 holds it together (the 3.0 of limited-range.yaml squeezes it
# below 3 m). The simulator uses a k-d tree: ~N·k pairs per tick instead of N².
name: large-swarm
swarm:
  agents: 200
  radius: 0.5
  start:
    grid: {shape: [8, 5, 5], spacing: 6.0, center: [0.0, 0.0, 30.0]}
    jitter: 0.2
observation:
  range: 15.0
  noise_std: 0.05
controller:
  response: spherical
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 60.0
  seed: 9
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
