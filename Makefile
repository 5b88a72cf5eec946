# Two entry points for a fresh machine: `make demo` and `make test`.
# Each creates .venv and installs the project when missing; quick when it is already there.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test lint docs bench bytecode clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	rm -f $(VENV)/.installed-*
	touch $@

# proact's compiled bytecode, next to the sources (the editable install writes none). Python
# reads it even where PYTHONDONTWRITEBYTECODE is set (that only stops writing), so every process,
# a study's worker processes too, skips compiling proact's modules (~1 s of CPU each); the
# up-to-date check makes this quick when nothing changed, and an edited module is compiled again.
# The safety filter's numba kernel is compiled into numba's on-disk cache the same way (once,
# ~6 s; then each process only loads it).
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q src/proact
	$(BIN)/python -c "from proact.control._pair_kernel import warm; warm()"

demo: bytecode
	$(BIN)/proact demo

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

# The documentation site (mkdocs.yml), built strict: a broken link or reference fails.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict -q

test: bytecode lint docs
	$(BIN)/pytest -q -n 2

bench: bytecode
	$(BIN)/proact bench

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache site
