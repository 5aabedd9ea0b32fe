# Blind spots, UVDAR pattern (spec section 7): a planar swarm of 25 agents (5x5 grid) with
# the vertical limit plus two 20-degree side gaps (80-100 and 260-280 degrees). A constant
# heading rate of 2 rad/s sweeps the gaps around every agent, so no neighbour stays hidden
# for long and the swarm holds together (at 0.5 rad/s neighbours hidden in a gap come
# closer than 3 m).
name: blind-uvdar
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  blind_spots: uvdar
  noise_std: 0.05
  heading_rate: 2.0
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
sim:
  duration: 120.0
  seed: 7
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
