# Two commands on a fresh machine: `make run` (a trial on the simulated plant) and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run test lint bench clean test-vcan test-netns

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

$(STAMP): $(PY) pyproject.toml
	$(PY) -m pip install -q -e '.[test,cluster]'
	touch $(STAMP)

# a 20 s trial on the simulated plant (never hardware: --plant sim), live view on a terminal
run: $(STAMP)
	$(VENV)/bin/crawlerbench run --plant sim --setup 3wd --ctrl slip --scenario nom

test: $(STAMP)
	$(VENV)/bin/ruff check crawlerbench tests benchmarks
	$(PY) -m pytest -q
	NETNS_PYTHON=$(abspath $(PY)) bash scripts/netns-tier

# the udp_multicast tier alone (a private loopback-only network namespace; skips where none can be made)
test-netns: $(STAMP)
	NETNS_PYTHON=$(abspath $(PY)) bash scripts/netns-tier -- -v

# the vcan tier (real SocketCAN): directly if vcan0 exists or can be made, else in a VM (docs/ci.md)
test-vcan: $(STAMP)
	VCAN_PYTHON=$(abspath $(PY)) bash scripts/vcan-vm

lint: $(STAMP)
	$(VENV)/bin/ruff check crawlerbench tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/bench_model.py
	$(PY) benchmarks/bench_loop.py

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache .ruff_cache
