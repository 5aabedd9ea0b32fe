"""visswarm-fly: vision-based multirotor swarming, from simulation to MAVLink drones."""

__version__ = "0.1.0"
