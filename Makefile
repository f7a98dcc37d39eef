# The two commands a newcomer needs: `make demo` and `make test`.
.PHONY: setup build demo test test-cpp test-python bench clean

VENV   := .venv
PY     := $(VENV)/bin/python
BUILD  := build/release

setup:
	@scripts/setup.sh

build:
	@cmake --build $(BUILD) -j$$(nproc)

demo: setup
	@$(PY) -m handoff_tools.cli demo

test: setup
	@$(MAKE) --no-print-directory test-cpp test-python

test-cpp:
	@cd $(BUILD) && ctest --output-on-failure -j2

test-python:
	@$(PY) -m pytest -q tests/python

bench: setup
	@scripts/bench

clean:
	rm -rf build python/handoff_tools/_generated python/handoff_tools/_runtime*.so
