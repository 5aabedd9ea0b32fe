# Leaders and followers (spec section 7): 25 agents on a 5x5 grid, planar response. Four
# leaders spread through the grid (ids 7, 9, 17, 19: the inner corners) get a target 50 m
# away; the 21 followers have no target and follow by sight alone. Later two leaders are
# released and the remaining two lead the swarm back.
name: leaders-followers
swarm:
  agents: 25
  radius: 0.5
  start:
    grid: {shape: [5, 5, 1], spacing: 6.0, center: [0.0, 0.0, 10.0]}
    jitter: 0.2
observation:
  noise_std: 0.02
controller:
  response: planar
  s_rep: 80.0
  s_att: 2.7
  s_vis: 1.5
  drag: 0.05
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 0.5}
sim:
  duration: 240.0
  seed: 4
flight:
  # Where it may fly for real: a secured agent takes a handed-out mission only with a
  # geofence. Generous: a `sim --agents` regrid of a few thousand stays inside; the
  # simulator checks only the starts and the targets against it.
  geofence: {min: [-200.0, -200.0, -1.0], max: [200.0, 200.0, 110.0]}
steps:
  # Swarm on (mission time 0): every agent is a follower until a step gives it a target.
  - at: 0.0
    name: leaders go
    target: {agents: [7, 9, 17, 19], position: [50.0, 0.0, 10.0]}
  - until: {com_within: 3.0, speed_below: 0.3, timeout: 120.0}
    name: release two leaders
    release: {agents: [9, 17]}
  - after: 0.0
    name: two leaders lead back
    target: {agents: [7, 19], position: [0.0, 0.0, 10.0]}
