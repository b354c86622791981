# The two set-up commands of the README: `make run` and `make test`.
# Each creates .venv (if missing) and installs what it needs.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: run test venv test-deps bench clean urdf

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

venv: $(BIN)/python
	$(BIN)/pip install -q -e .

run: venv
	$(BIN)/mlg analyze --out $(OUT)
	$(BIN)/mlg optimize --out $(OUT)

test-deps: $(BIN)/python
	$(BIN)/pip install -q -e ".[test]"
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "installing Debian chromium for the browser test"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; }

# Two workers, each test to whichever worker is free (--dist loadgroup), but for the files that
# tests/conftest.py keeps together for their module fixtures; the longest tests go out first
# (tests/conftest.py) so that both workers finish together.  docs/benchmarks.md ("suite"): where
# the time goes; benchmarks/suite.py measures it.
test: test-deps
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup

# urdf/mlg.urdf is generated from urdf/mlg.urdf.xacro (Table 1's numbers as xacro args), and the
# nose gear's urdf/nlg.urdf from urdf/nlg.urdf.xacro; tests/test_xacro_source.py and
# tests/test_nlg_source.py check that the committed files are fresh generations.
# urdf/ is a symlink to mlg_pin/data/, where the bundled gears live (they ship in the package):
# the real paths are written so that the generated file lands there whatever urdf/ is.
DATA := mlg_pin/data
urdf: venv
	$(BIN)/python -m mlg_pin.model.xacro_source $(DATA)/mlg.urdf.xacro $(DATA)/mlg.urdf
	$(BIN)/python -m mlg_pin.model.xacro_source $(DATA)/nlg.urdf.xacro $(DATA)/nlg.urdf

bench: venv
	$(BIN)/pip install -q -e ".[bench]"
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(OUT) build *.egg-info
