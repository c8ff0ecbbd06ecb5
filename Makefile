# Two commands do all the set-up: `make demo` and `make test` (see README.md).
PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test test-all lint bench venv clean

venv: $(STAMP)

$(STAMP): setup.py setup.cfg package.xml
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/rpc-demo --out out

test: $(STAMP)
	$(VPY) -m pytest -q test

test-all: $(STAMP)
	$(VPY) -m pytest -q -m '' test

# ament_flake8 / ament_pep257 rules through ruff (ruff.toml), mypy on the public API (setup.cfg).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

# Benchmarks (docs/benchmarks.md); OMPL and TOPP-RA are benchmark-only references. The long
# robustness runs are separate: bench/soak.py and bench/fuzz_wire.py (docs/reliability.md).
bench: $(STAMP)
	$(VPY) -m pip install --quiet ompl==2.0.1 toppra==0.6.10
	for f in bench/bench_*.py; do echo "== $$f"; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST $(VPY) $$f || exit 1; done

clean:
	rm -rf $(VENV) out build install log *.egg-info
