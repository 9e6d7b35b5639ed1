# VoliroX ground station + SIL simulator. `make run` and `make test` do all set-up themselves.
SHELL := /bin/bash
export UV_PYTHON_DOWNLOADS := never
export PATH := $(HOME)/.local/bin:$(PATH)
UV := $(shell command -v uv 2>/dev/null || echo $(HOME)/.local/bin/uv)
CHROMIUM ?= /usr/bin/chromium
HOST ?= 127.0.0.1
PORT ?= 8000
VISER_PORT ?= 8080
DATA_DIR ?= data

.PHONY: help run test test-fast lint bench screenshots setup uv sync frontend chromium postgres clean mutation

help:
	@echo "make run    - start the bundled simulator and the ground station (prints the URL)"
	@echo "make test   - install everything and run every test suite"
	@echo "make lint   - ruff + mypy (strict on voliro_core, voliro_sim) + import contracts"
	@echo "make bench  - run benchmarks/ (JSON lines)"
	@echo "make screenshots - refresh docs/screenshots from the browser journey"
	@echo "make mutation - mutmut over the math core, prints the surviving mutants (slow; docs/mutation.md)"

$(UV):
	@command -v uv >/dev/null 2>&1 || python3 -m pip install --quiet --user uv || python3 -m pip install --quiet --break-system-packages --user uv

uv: $(UV)

sync: uv
	$(UV) sync --frozen

frontend:
	@if [ -f frontend/package.json ]; then \
	  cd frontend && (npm ci --no-audit --no-fund || npm install --no-audit --no-fund) && npm run build; \
	fi

chromium:
	@if [ ! -x $(CHROMIUM) ]; then \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null; \
	fi

# The catalog suites run on a throwaway PostgreSQL server too (tests/_support/postgres.py).
postgres:
	@if ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql) >/dev/null; \
	fi

setup: sync frontend

test: setup chromium postgres
	VOLIRO_REQUIRE_BROWSER=1 VOLIRO_REQUIRE_POSTGRES=1 $(UV) run pytest tests
	@if [ -f frontend/package.json ]; then cd frontend && npm test; fi

screenshots: setup chromium
	VOLIRO_REQUIRE_BROWSER=1 VOLIRO_UPDATE_SCREENSHOTS=1 $(UV) run pytest tests/e2e/test_journey.py tests/e2e/test_journey_failsafe.py tests/e2e/test_screens.py

test-fast: sync
	$(UV) run pytest tests -m "not slow and not browser"

lint: sync
	$(UV) run ruff check core sim backend tests benchmarks
	$(UV) run mypy core/voliro_core sim/voliro_sim backend/voliro_gcs
	$(UV) run lint-imports

bench: sync
	@for b in benchmarks/bench_*.py; do echo "# $$b" >&2; $(UV) run python $$b || exit 1; done

# scripts/run_stack.py waits for the API and the 3D view to listen, then prints the URL, the
# token and how to stop.
run: setup
	$(UV) run python scripts/run_stack.py --host $(HOST) --port $(PORT) \
	  --viser-port $(VISER_PORT) --data-dir $(DATA_DIR)

# Not part of `make test` (it runs the unit tests once per mutant): scripts/mutation.py.
mutation: sync
	$(UV) run python scripts/mutation.py

clean:
	rm -rf .venv frontend/node_modules frontend/dist .pytest_cache .mypy_cache .ruff_cache .mutation
