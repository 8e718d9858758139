# The two commands a newcomer needs are `make demo` and `make test` (see README.md).
.PHONY: setup demo test test-all lint clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash -c 'source env.sh && tac demo'

test: setup
	@bash scripts/test.sh

test-all: setup
	@bash scripts/test.sh -m ""

lint: setup
	@.venv/bin/ruff check src tests tac_* scripts

clean:
	rm -rf build install log env.sh
