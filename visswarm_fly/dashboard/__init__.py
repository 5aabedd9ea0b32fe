"""The live dashboard of `mission run --dashboard [HOST:]PORT` (and `demo --dashboard`).

- `snapshot`: typed snapshots of the swarm (agents' latest poses and statuses, the steps);
- `commands`: the operator's button presses, validated (pure);
- `server`: an aiohttp server (the page, a websocket pushing snapshots at >= 10 Hz, the
  command endpoint), every request checked against the run's random token;
- `station_feed`: the two small callables that connect a running `MissionStation`
  (snapshot of it, commands into it) without changing the station.
"""
