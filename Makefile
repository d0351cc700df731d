# The two commands of the README's quick start: `make run` and `make test`.
# Each creates the virtual environment and installs the project on first use.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/rhino-hil

# Two workers, each taking whole test files (module fixtures such as a scenario run are set up once).
test: $(STAMP)
	$(VENV)/bin/pytest -q -rs -n 2 --dist loadfile

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

bench: $(STAMP)
	$(VENV)/bin/rhino-hil bench codec
	$(VENV)/bin/virtual-rhino bench

clean:
	rm -rf $(VENV) build *.egg-info
