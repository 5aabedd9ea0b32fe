# Two commands set everything up on a fresh machine with only python3 and make.
VENV  ?= .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# tests/view opens pages in Debian's chromium (driven by the playwright package, never its
# own browser download); installed once when missing (we run as root on CI machines).
BROWSER_STAMP := $(VENV)/.chromium-stamp

.PHONY: test demo lint bench clean compare-demo

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

# The onboard agent's kernels compiled ahead of time from the model's source (numba.pycc):
# agents then run without numba (visswarm_fly/jit). Rebuilt when that source changes.
KERNELS := visswarm_fly/jit/_kernels.json
$(KERNELS): $(STAMP) $(wildcard visswarm_fly/core/*.py visswarm_fly/dynamics/*.py visswarm_fly/jit/*.py) visswarm_fly/build_kernels.py
	$(PY) -m visswarm_fly.build_kernels

$(BROWSER_STAMP): $(STAMP)
	command -v chromium >/dev/null || (apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium)
	touch $(BROWSER_STAMP)

# The kernels' build and the lint side by side (each mostly one core), then the lanes.
test: $(STAMP) $(BROWSER_STAMP)
	$(MAKE) --no-print-directory -j2 $(KERNELS) lint
	$(PY) tests/lanes.py

lint: $(STAMP)
	$(VENV)/bin/ruff check visswarm_fly tests bench
	$(VENV)/bin/mypy

demo: $(STAMP) $(KERNELS)
	$(VENV)/bin/visswarm-fly demo

# docs/img/compare-demo.png (docs/simulator.md): the demo mission simulated and flown, overlaid
compare-demo: $(STAMP) $(KERNELS)
	rm -rf runs/compare-demo
	$(VENV)/bin/visswarm-fly demo --out runs/compare-demo/demo-flight
	$(VENV)/bin/visswarm-fly sim mission/demo.yaml --out runs/compare-demo/demo-sim
	$(VENV)/bin/visswarm-fly compare runs/compare-demo/demo-sim runs/compare-demo/demo-flight \
	  -o docs/img/compare-demo.png

bench: $(STAMP)
	$(PY) bench/bench_core.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
