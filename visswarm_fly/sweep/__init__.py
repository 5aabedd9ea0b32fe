"""`visswarm-fly sweep`: mission settings × seeds, run in parallel (docs/simulator.md, "Sweeps").

`spec` reads a sweep file, `plan` turns it into runs (pure: no I/O but reading the base
mission), `worker` runs one of them in a worker process, `engines` hands the runs to local
processes or a Dask cluster, `figures` derives torn apart / collided / time to target /
oscillation from a run directory, `results` writes sweep.csv and sweep.png.
"""
