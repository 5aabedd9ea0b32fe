# Shared goal (spec section 7): all 25 agents (5x5 grid, spherical response) get the same
# target. The swarm travels as one body; its centre of mass settles near the target while
# no agent reaches the exact point. When the centre of mass is within 0.5 m of the target
# and the swarm slower than 0.5 m/s, the swarm gets a new target, then a third one.
name: shared-goal
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 20.0]}
    jitter: 0.2
observation:
  noise_std: 0.05
controller:
  response: spherical
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}
sim:
  duration: 240.0
  seed: 3
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  - at: 0.0
    name: first goal
    target: {agents: all, position: [40.0, 0.0, 20.0]}
  - until: {com_within: 0.5, speed_below: 0.5, timeout: 100.0}
    name: second goal
    target: {agents: all, position: [40.0, 40.0, 20.0]}
  - until: {com_within: 0.5, speed_below: 0.5, timeout: 100.0}
    name: back home
    target: {agents: all, position: [0.0, 0.0, 20.0]}
