"""Studies over many gears: tolerance studies (``mlg tolerance``) and maps (``mlg map``); computing
only (no cluster started, no file but the chunk folder written).

``spec`` reads a study's TOML spec, ``evaluate`` solves one gear per sample (warm-started),
``engine`` runs chunks of samples through the executor it is given (``app.executor``: Dask or
local processes) and keeps them for resuming, ``tolerance`` draws the design and computes the
statistics, ``gridmap`` the maps.  The drivers are ``app.tolerance`` and ``app.map``, the
renderers ``report.studies``.
"""
