# Two commands for a newcomer:  `make run`  and  `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
OUT ?= out/demo

.PHONY: setup setup-test run test test-fast bench clean

setup:
	bash scripts/setup.sh

# The test suite also needs pytest (with pytest-xdist), Playwright and Debian's chromium (the replay's browser test).
setup-test:
	bash scripts/setup.sh --test

# The main job on the embedded default: NBT exploration of the test can, 20 actions.
run: setup
	$(VENV)/bin/actor-drake explore --object can --strategy nbt --actions 20 --out $(OUT)

# One pytest worker per core; a module's tests stay on one worker (they share its fixtures).
test: setup-test
	ACTOR_DRAKE_REQUIRE_BROWSER=1 $(PY) -m pytest -n auto --dist loadscope

# The fast tier: everything that runs no full episode, no sweep and no multi-process training.
test-fast: setup-test
	$(PY) -m pytest -n auto --dist loadscope -m "not slow"

bench: setup
	$(PY) -m benchmarks

clean:
	rm -rf $(VENV) out
