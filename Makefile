# The two commands the README starts with:
#   make run    set up .venv and run the daemon on its embedded default configuration
#   make test   set up everything the tests need and run the whole suite
.PHONY: run test setup setup-test bench lint lint-only clean

ARGS ?=

run: setup
	.venv/bin/faced run $(ARGS)

test: setup-test
	@$(MAKE) --no-print-directory lint-only
	.venv/bin/python -m pytest $(ARGS)

setup:
	@tools/setup.sh run

setup-test:
	@tools/setup.sh test

lint: setup-test lint-only

# the checkers alone (make test runs them first; configured in pyproject.toml)
lint-only:
	.venv/bin/ruff check faced tests bench tools
	.venv/bin/mypy

bench: setup-test
	.venv/bin/python -m bench

clean:
	rm -rf .venv build *.egg-info
