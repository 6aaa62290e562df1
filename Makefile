# Set-up and routine commands. `make test` and `make demo` work on a fresh clone:
# they create .venv when missing and install the package with its extras under
# constraints.txt (which pins torch to the CPU build that these machines carry).
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: mutation-fork install test test-fast demo bench lint docs clean mutation

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt torch==2.13.0
	$(PY) -m pip install --quiet -c constraints.txt -e ".[render,contrib,dask,dev,bench,tensorboard]"
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

demo: $(STAMP)
	$(PY) examples/demo.py

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# Mutation testing (mutmut 3, the `mutation` extra), one core module at a time with only
# that module's tests, under nice: far too slow for CI on 2 cores (minutes to an hour a
# module). MODULES="agents/trlspi sb3" picks modules, MUTATION_ARGS="--functions TrLSPI._learn
# --budget-min 20" some functions and a time limit; results in build/mutation/<module>/
# (score.json; `mutmut results` there lists the survivors). See docs/testing.md.
mutation: $(STAMP)
	@$(PY) -c "import mutmut" 2>/dev/null || $(PY) -m pip install --quiet -c constraints.txt -e ".[mutation]"
	$(PY) tests/mutation/run_mutmut.py $(MODULES) $(MUTATION_ARGS)

# The same mutants (mutmut's own generator) run without `mutmut run`: one forked pytest per
# mutant under a CPU-seconds limit, resumable; results in build/mutation_fork/<module>/results.json.
# MODULE=mapping/projection (one module), MUTATION_ARGS="--cpu-limit 60 --names FILE"; the fast
# way (docs/testing.md, session 7): MUTATION_ARGS="--by-file --collect-once --fast-first --cpu-limit 60".
mutation-fork: $(STAMP)
	@$(PY) -c "import mutmut" 2>/dev/null || $(PY) -m pip install --quiet -c constraints.txt -e ".[mutation]"
	nice -n 10 $(PY) tests/mutation/run_mutants.py $(MODULE) $(MUTATION_ARGS)

# API reference from the numpydoc docstrings (Sphinx autodoc + numpydoc), warnings as
# errors; docs/_build/html/index.html. The docs extra is installed on first use.
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -c constraints.txt -e ".[docs]"
	@touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(VENV)/bin/sphinx-build -E -W --keep-going -q -b html docs/api docs/_build/html

lint: $(STAMP)
	$(VENV)/bin/ruff check gym_transfer envs tests examples benchmarks
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) build *.egg-info docs/_build
