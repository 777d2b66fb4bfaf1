# vvplan — the two commands: `make demo` and `make test`. Both build the environment first.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.vvplan-installed
EXTRAS ?= dev,ray
# pytest workers: the suite is CPU-bound; 2 cores on the reference machine.
TEST_WORKERS ?= 2

.PHONY: setup system-deps demo test lint bench clean

setup: $(STAMP)

# System packages: open3d (0.19/0.20) links libusb-1.0 and fails to import without it.
system-deps:
	@bash scripts/system-deps.sh

$(STAMP): pyproject.toml scripts/system-deps.sh
	@bash scripts/system-deps.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[$(EXTRAS)]'
	$(PY) -c "import open3d, rerun, shapely, rosbags, mcap, pyvoronoi, numba; print('vvplan environment ready')"
	@touch $(STAMP)

demo: setup
	$(VENV)/bin/vvplan demo --force

test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

# mypy is strict on planner/ and replay/ (pyproject.toml), plain on perception/ and eval/.
lint: setup
	$(VENV)/bin/ruff check replay perception planner eval tests scripts
	$(VENV)/bin/mypy planner replay perception eval

bench: setup
	$(VENV)/bin/vvplan bench --scenarios 100 --workers 1 --out runs/bench --force

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
