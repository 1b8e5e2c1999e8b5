"""Campaigns of the core on Dask (``edt-sweep``): parameter sweeps and Monte Carlo runs.

``spec`` reads a campaign file into runs, ``program`` gives each run its current, ``run`` executes one
run in-process and ``merit`` computes its figures of merit, ``campaign`` runs them on a Dask cluster,
``results`` keeps the Parquet table, ``trajectories`` the optional Zarr store, ``plots`` draws them and
``cli`` is the command. docs/sweeps.md is the reference. No ROS anywhere.
"""
