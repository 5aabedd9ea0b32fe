# The demo flight (flown for real by `visswarm-fly demo`: SITL vehicles, onboard agents and
# the ground station; the simulator flies it too). Five agents stand on the ground in a
# row 6 m apart along x (east), like the SITL default fleet. They take off to 10 m, fly a
# shared goal 30 m north, then a leaders-followers leg (agents 2 and 4 are released and
# follow by sight while 1, 3 and 5 lead back), and land. About 100 s of flight.
# `start.positions` are where the agents are after takeoff, before the swarm starts: in
# flight the ground station takes everyone off and sends them there before mission time 0,
# the simulator starts there. At mission time 0 (swarm on) they hold the row (`position:
# here`): without that step every agent would be a follower from the start.
# Gains: the "simulation of the real flight" row of the model's parameter table (S_att 3, S_vis 10,
# D 0.75) with the real-flight altitude band; the target PID is the real-flight xy one
# with its output clipped to 1.5 m/s^2 (instead of 4) to keep the demo gentle.
name: demo
swarm:
  agents: 5
  radius: 0.5
  start:
    positions:
      - [0.0, 0.0, 10.0]
      - [6.0, 0.0, 10.0]
      - [12.0, 0.0, 10.0]
      - [18.0, 0.0, 10.0]
      - [24.0, 0.0, 10.0]
    jitter: 0.0
origin: {lat: 50.0764, lon: 14.4180, alt: 300.0}
observation:
  noise_std: 0.0
controller:
  response: planar
  s_rep: 80.0
  s_att: 3.0
  s_vis: 10.0
  drag: 0.75
  target: {kp: 0.2, ki: 0.005, kd: 0.9, max: 1.5}
  altitude_band: {min: 8.0, max: 12.0, kp: 0.7, ki: 0.05, kd: 1.3, max_accel: 5.0}
sim:
  duration: 170.0
  max_speed: 3.0
  max_accel: 3.0
  seed: 0
flight:
  takeoff_altitude: 10.0
  max_speed: 3.0
  max_accel: 3.0
  geofence: {min: [-30.0, -30.0, -1.0], max: [60.0, 70.0, 25.0]}
steps:
  - at: 0.0
    name: hold the row
    target: {agents: all, position: here}
  - after: 10.0
    name: shared goal
    target: {agents: all, position: [12.0, 30.0, 10.0]}
  - until: {com_within: 1.5, speed_below: 0.3, timeout: 50.0}
    name: release 2 and 4
    release: {agents: [2, 4]}
  - after: 0.0
    name: leaders lead back
    target: {agents: [1, 3, 5], position: [12.0, 0.0, 10.0]}
  - after: 20.0
    name: all home
    target: {agents: all, position: [12.0, 0.0, 10.0]}
  - until: {com_within: 1.0, speed_below: 0.3, timeout: 40.0}
    name: land
    land: {agents: all}
