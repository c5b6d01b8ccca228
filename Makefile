# rim: `make demo` runs the bench end to end; `make test` runs the fast test suite.
# Both set everything up first on a fresh machine (see ci/setup.sh).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup test test-slow demo bench clean

setup:
	@VENV=$(VENV) bash ci/setup.sh

test: setup
	$(PY) -m pytest -q

# the report screenshot test opens report.html in headless Chromium (Debian's package)
test-slow: setup
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium >/dev/null; } || echo "chromium missing: the report screenshot test will be skipped"
	$(PY) -m pytest -q -m slow

demo: setup
	@VENV=$(VENV) bash ci/demo.sh

# Run as modules from the repository root. benchmarks.geometry_units is not listed: it needs
# rendered LED fields as arguments (see its docstring).
BENCHMARKS := decode sensor render correct bundle track track_scores bench_scaling nanpercentile

bench: setup
	@for m in $(BENCHMARKS); do echo "== benchmarks.$$m"; $(PY) -m benchmarks.$$m || exit 1; done

clean:
	rm -rf out .pytest_cache
