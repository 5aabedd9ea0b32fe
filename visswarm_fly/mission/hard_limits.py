"""The defaults of an agent's own hard limits (`visswarm-fly agent --max-radius`,
`--max-altitude`; `mission.physical.HardLimits`), in a module of their own: the agent's
command line reads them before the process blocks its stop signals, when nothing that
starts a thread (numpy's BLAS) may be imported yet."""

DEFAULT_MAX_RADIUS = 1000.0  # m: a field's size; beyond it a point is a typo or an attack
DEFAULT_MAX_ALTITUDE = 120.0  # m: the common regulatory ceiling (EU open category, ~400 ft)
