"""The SITL stub: simulated multirotors that speak MAVLink 2 like PX4.

Use it in-process (tests, tools) or as `visswarm-fly sitl --count N --base-port P`.

    from visswarm_fly.sitl import Fleet, WindConfig
    with Fleet(count=3, base_port=24000) as fleet:      # real time, background thread
        v = fleet.vehicles[0]                           # sysid 1
        v.state.position, v.state.mode, v.state.armed   # local NED about its home, m
        v.set_wind(WindConfig(steady=(0.3, 0.0, 0.0), gust_std=0.2, seed=1))
        v.set_param("COM_DISARM_PRFLT", 2.0)

Ports and ids (docs/sitl.md): vehicle i (0-based) is system id i+1, component 1; it
sends to 127.0.0.1:(base+i) from its own port base+40+i and answers whoever sends it
MAVLink there (base defaults to 14540, so MAVSDK connects with `udpin://0.0.0.0:14540+i`).

Frames: LOCAL_POSITION_NED is local NED about the vehicle's own home, exactly as PX4
(EKF origin = home). GLOBAL_POSITION_INT / GPS_RAW_INT carry WGS84 lat/lon and AMSL
altitude of the same point. Homes come from sitl/fleet.yaml or default to a row 6 m
apart along east from lat 50.0764, lon 14.4180, alt 300 m (the mission files' default
`origin`): vehicle i's home is i*6 m east of it. So a client that wants one shared
frame (the onboard agent: the mission's ENU about the mission origin) converts the
global position, not the local one. See docs/sitl.md for messages, rates, commands,
parameters, modes, failsafes and what is not modelled.

Traffic: `FleetConfig(traffic=TrafficScript(...))` (or `traffic:` in the fleet file, or
`visswarm-fly sitl --mission FILE` for the mission's `world.traffic`) makes every vehicle
report each scripted outsider present as ADSB_VEHICLE, 2 Hz each (`sitl.traffic`);
`fleet.start_traffic()` sets its time 0.
"""

from visswarm_fly.sitl.fleet import Fleet
from visswarm_fly.sitl.fleet_config import FleetConfig, load_fleet_file
from visswarm_fly.sitl.geodesy import GeoPoint, geodetic_to_ned, ned_to_geodetic
from visswarm_fly.sitl.modes import FlightMode
from visswarm_fly.sitl.physics import WindConfig
from visswarm_fly.sitl.traffic import TrafficScript
from visswarm_fly.sitl.vehicle import Vehicle, VehicleState

__all__ = [
    "Fleet",
    "FleetConfig",
    "FlightMode",
    "GeoPoint",
    "TrafficScript",
    "Vehicle",
    "VehicleState",
    "WindConfig",
    "geodetic_to_ned",
    "load_fleet_file",
    "ned_to_geodetic",
]
