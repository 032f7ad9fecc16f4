# hil-bench: the two commands a user needs are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export CI ?=
export RERUN_ANALYTICS ?= 0
# Python's bytecode cache on even where the environment turns it off: make test starts three
# pytest processes and many node processes, and pytest's rewritten test modules alone take ≈ 3.5 s
# to rebuild in each one without it.
export PYTHONDONTWRITEBYTECODE :=

LOCK := requirements.txt

.PHONY: demo test bench soak lint venv upgrade reference clean

# Every dependency, direct and transitive, dev tools and the build backend included, comes from
# the lock file with its hash; the project itself is installed editable on top, without deps.
$(STAMP): $(LOCK) pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes -r $(LOCK)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	scripts/isolated $(BIN)/hil-bench run scenarios/abs_dry_asphalt.yaml --transport zenoh \
		--mode lockstep --out runs/demo --rerun save

# Two stages: the tests that may share the machine run on $(TEST_WORKERS) workers (pytest-xdist);
# those marked `serial` (realtime runs, soaks, the default endpoints) then run one at a time, so
# that no other test's load or port enters their timing.
TEST_WORKERS ?= 2
test: $(STAMP)
	$(BIN)/python -m hil_bench.estimators.compile_kernels
	scripts/isolated $(BIN)/python -m pytest -q -ra -m "not serial" -n $(TEST_WORKERS)
	scripts/isolated $(BIN)/python -m pytest -q -ra -m serial

bench: $(STAMP)
	scripts/isolated $(BIN)/hil-bench bench all

soak: $(STAMP)
	scripts/isolated $(BIN)/hil-bench soak --duration 600 --transport zenoh --out runs/soak-zenoh
	scripts/isolated $(BIN)/hil-bench soak --duration 600 --transport can --out runs/soak-can

# A deliberate move to new releases: re-resolve the lock within pyproject's ranges, reinstall, test.
upgrade: $(STAMP)
	$(BIN)/uv pip compile pyproject.toml --extra dev --universal --python-version 3.10 \
		--generate-hashes --upgrade --quiet -o $(LOCK)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes -r $(LOCK)
	@touch $(STAMP)
	$(MAKE) test

# A deliberate change of behaviour: regenerate tests/reference (commit it with the reason).
reference: $(STAMP)
	$(BIN)/python tests/reference/reference.py

lint: $(STAMP)
	$(BIN)/ruff check hil_bench tests
	$(BIN)/ruff format --check hil_bench tests

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
