"""Renderers only: typed results -> JSON (``schema``: one layout, one unit convention), Markdown
and figures, written through ``mlg_pin.files`` into a folder the driver (``mlg_pin.app``) owns.
``analyze`` (summary.json), ``markdown`` (report.md), ``branches`` (the branch files),
``figures``, ``actuator``, ``optimize`` (optimization.json), ``check`` and ``info`` (``mlg
check`` / ``mlg info``), ``comparison`` and ``calibration`` (the docs' generated tables); shared
words and formats in ``text``."""
