# `make demo` runs the main job on the embedded default; `make test` runs the test suite.
# Both set the project up on first use (scripts/setup.sh); `make test` also installs, where
# missing, what only the tests need (scripts/setup_test.sh: Chromium, Slurm) and ends with the
# reasons of any skipped test.
VENV ?= .venv
PY := $(VENV)/bin/python
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test setup setup-test bench-mutation-setup bench-mutation clean

$(VENV)/.installed: requirements.txt pyproject.toml scripts/setup.sh scripts/apt_install.sh scripts/install_torch.sh
	bash scripts/setup.sh

setup: $(VENV)/.installed

setup-test: $(VENV)/.installed
	bash scripts/setup_test.sh

demo: $(VENV)/.installed
	$(PY) scripts/demo_loop.py --out out/demo --fresh

test: setup-test
	$(PY) -m pytest -q -rs tests

# the mutation-testing benchmark (not CI; hours for everything: see benchmarks/bench_mutation.py)
bench-mutation-setup: $(VENV)/.installed
	$(PY) -m pip install -r requirements-bench.txt

bench-mutation: bench-mutation-setup
	$(PY) benchmarks/bench_mutation.py

clean:
	rm -rf out
