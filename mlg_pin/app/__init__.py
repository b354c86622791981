"""The application layer: one driver per command (it owns the output folder, loads the gear once,
takes a typed job, calls analysis / design / studies, hands typed results to the renderers), and
``executor``, the one way to run work in parallel (forked local processes or a Dask cluster)."""
