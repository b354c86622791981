"""The application layer: one driver per ``mlg`` command (it owns its outputs, loads the gear
once, takes a typed job from the command line, calls analysis/design/studies and hands typed
results to the renderers)."""
