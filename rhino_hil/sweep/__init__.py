"""``rhino-hil sweep``: a scenario over a parameter grid times seeds, on every core or a Dask cluster."""
