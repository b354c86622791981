"""Outputs (written through ``mlg_pin.files``): ``figures``, ``analyze`` (``mlg
analyze``: summary.json, report.md, branches), ``optimize`` (``mlg optimize``), ``info``
(``mlg info``), ``comparison`` and ``calibration`` (the docs' generated tables)."""
