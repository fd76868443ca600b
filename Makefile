# `make demo` runs the main job on the embedded default; `make test` runs the test suite.
# Both set the project up on first use (scripts/setup.sh).
VENV ?= .venv
PY := $(VENV)/bin/python
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test setup clean

$(VENV)/.installed: requirements.txt pyproject.toml scripts/setup.sh
	bash scripts/setup.sh

setup: $(VENV)/.installed

demo: $(VENV)/.installed
	$(PY) scripts/demo_loop.py --out out/demo --fresh

test: $(VENV)/.installed
	$(PY) -m pytest -q tests

clean:
	rm -rf out
