"""The application layer: one driver per command (``mlg analyze`` is ``app.analyze``, ``mlg
optimize`` is ``app.optimize``, ...).  A driver owns its output folder, loads the gear once, calls
``analysis`` / ``design`` / ``studies`` and hands their typed results to ``report`` and ``viewer``;
``mlg_pin.cli`` only parses the command line and calls it.  ``executor`` is the one way to run work
in parallel: forked local processes or a Dask cluster, behind one API."""
