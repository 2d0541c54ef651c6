# The two commands of the README:
#   make run    install, migrate the embedded SQLite database, load the preset
#               and a demo field log, start the service and dashboard
#   make test   install (with test extras and the browser), run the whole suite
VENV ?= .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: install install-test run demo test lint bench clean

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed pyproject.toml
	$(PY) -m pip install -q -e ".[test]"
	touch $@

install: $(VENV)/.installed

install-test: $(VENV)/.installed-test
	bash scripts/ensure-browser.sh
	bash scripts/ensure-postgres.sh

run: install
	$(VENV)/bin/shm db upgrade
	$(VENV)/bin/shm demo
	$(VENV)/bin/shm serve --host $(HOST) --port $(PORT)

demo: install
	$(VENV)/bin/shm db upgrade
	$(VENV)/bin/shm demo

test: install-test
	bash scripts/test.sh

lint: install-test
	$(VENV)/bin/ruff check model service tests bench
	$(VENV)/bin/ruff format --check model service tests bench

bench: install-test
	bash scripts/bench.sh

clean:
	rm -rf $(VENV) .pytest_cache shm.db test-artifacts
