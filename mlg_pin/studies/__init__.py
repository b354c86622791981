"""Studies over many gears on Dask: tolerance studies (``mlg tolerance``) and maps (``mlg map``).

``spec`` reads a study's TOML spec, ``evaluate`` solves one gear per sample (warm-started),
``engine`` runs chunks of samples on a Dask cluster and keeps them for resuming, ``tolerance``
draws the design and computes the statistics, ``gridmap`` the maps, ``report`` writes the files.
"""
