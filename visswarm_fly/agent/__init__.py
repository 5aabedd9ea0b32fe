"""The onboard agent (`visswarm-fly agent`): one asyncio process per vehicle (docs/agent.md).

    command.py        the CLI subcommand
    agent.py          start-up, tasks, shutdown
    ticker.py         the 30 Hz control loop: commands, vehicle events, safety, setpoints
    lifecycle.py      the pure state machine of commands and events
    safety.py         pure safety decisions and the clamps of every command
    control_loop.py   the core SwarmController for one agent, and loop timing
    setpoints.py      ENU commands -> clamped NED setpoints and type masks (pure)
    vehicle.py        the autopilot link through MAVSDK 4 (the only MAVLink edge)
    watchdog.py       the thread that brakes and holds a stalled loop
    status_report.py  status messages and the run summary
    run_log.py        structured JSON logs
"""
