# CubeSat Bench — the two commands that set up a fresh machine are `make run` and `make test`.
PY      ?= python3
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
OUT     ?= runs/quickstart

.PHONY: setup run test test-fast bench-perf peers validate vcan clean lint-imports

$(STAMP): pyproject.toml
	test -x $(VPY) || $(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(VPY) -m bench run scenarios/quickstart.toml --out $(OUT) --overwrite

test: $(STAMP)
	$(VPY) -m pytest -q -m "not slow"

test-all: $(STAMP)
	$(VPY) -m pytest -q

# Basilisk for the side-by-side plant benchmark (optional; see pyproject.toml's peers extra)
peers: $(STAMP)
	$(VPY) -m pip install --quiet --no-deps bsk==2.12.1
	$(VPY) -m pip install --quiet colorama==0.4.6 pooch==1.9.0

bench-perf: $(STAMP)
	$(VPY) -m benchmarks.run --out benchmarks/results.json

validate: $(STAMP)
	$(VPY) -m bench validate --out out/validation --doc docs/validation.md

lint-imports: $(STAMP)
	$(VENV)/bin/lint-imports

vcan:
	@if modprobe vcan 2>/dev/null; then \
	  ip link show vcan0 >/dev/null 2>&1 || ip link add dev vcan0 type vcan; \
	  ip link set up vcan0 && echo "vcan0 is up"; \
	else \
	  echo "This kernel has no vcan module (no SocketCAN): use the python-can-remote transport instead (cubesat-bench doctor)."; \
	fi

clean:
	rm -rf out build *.egg-info .pytest_cache
