# bench/bench_hold_delay.py's mission: tests/rehearsal/test_impaired_swarm.py's shared-goal
# flight (four agents 6 m apart, a goal 12 m north, hold 25 s, land). The test checks that
# this file is its mission; the bench sets observation.fadar and sim per case.
name: impaired-swarm  # each case names its own run
swarm:
  agents: 4
  radius: 0.5
  start:
    positions:
    - [0.0, 0.0, 5.0]
    - [6.0, 0.0, 5.0]
    - [12.0, 0.0, 5.0]
    - [18.0, 0.0, 5.0]
controller:
  response: planar
  s_att: 3.0
  s_vis: 10.0
  drag: 0.75
  target: {kp: 0.2, ki: 0.0, kd: 0.9, max: 1.0}
sim: {duration: 40.0}
flight: {takeoff_altitude: 5.0, max_speed: 2.0, max_accel: 2.0, ground_hold_after: 5.0,
  ground_land_after: 10.0}
steps:
- at: 0.0
  name: hold
  target: {agents: all, position: here}
- at: 8.0
  name: shared goal
  target: {agents: all, position: [9.0, 12.0, 5.0]}
- until: {com_within: 1.5, speed_below: 0.5, timeout: 30.0}
  name: arrived
  target: {agents: all, position: [9.0, 12.0, 5.0]}
- after: 25.0
  name: land
  land: {agents: all}
