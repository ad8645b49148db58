# The two commands: `make demo` and `make test`. Both set up what is missing first.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint setup system-deps clean docs fuzz fuzz-long

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,render,plot,aac,serve,export,batch]'
	touch $(STAMP)

# the JavaScript side (mp4fba/web): the Khronos glTF validator the export tests run
WEB_STAMP := mp4fba/web/node_modules/.installed
$(WEB_STAMP): mp4fba/web/package.json mp4fba/web/package-lock.json
	npm ci --prefix mp4fba/web --no-audit --no-fund
	touch $(WEB_STAMP)

setup: system-deps $(STAMP) $(WEB_STAMP)

system-deps:
	@bash .ci/system-deps

demo: setup
	$(BIN)/python -m mp4fba demo examples -o build/demo

# pymp4 pins construct 2.8.8 (we use 2.10), so it reads our files from its own venv
PYMP4 := .venv-pymp4/.installed
$(PYMP4):
	$(PY) -m venv .venv-pymp4 && .venv-pymp4/bin/pip install -q pymp4
	touch $(PYMP4)

# the FBA coder and .fap/.bap writer tests run again in pure Python, the fallback where no compiler is
FBA_CODER_TESTS := tests/test_fba_arith.py tests/test_fba_codec.py tests/test_fba_refstreams.py \
	tests/test_bapfile.py tests/test_fapfile.py

# GPAC's JavaScript MP4Box (tests/judges, pinned by its package-lock.json) judges our MP4s
JUDGES := tests/judges/node_modules/.package-lock.json
$(JUDGES): tests/judges/package-lock.json
	npm ci --prefix tests/judges --no-audit --no-fund

test: setup $(PYMP4) $(JUDGES)
	$(BIN)/python -m pytest
	node --test mp4fba/web/test/
	MP4FBA_PURE_PYTHON=1 $(BIN)/python -m pytest $(FBA_CODER_TESTS)

# the API reference (MkDocs + mkdocstrings, mkdocs.yml) into build/docs; a warning fails it
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -m pip install -q -e '.[docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/mkdocs build --strict --quiet

# coverage-guided fuzzing (atheris): every reader for SECONDS each; crashes land in build/fuzz/
SECONDS ?= 60
FUZZ_STAMP := $(VENV)/.fuzz-installed
$(FUZZ_STAMP): $(STAMP)
	$(BIN)/python -m pip install -q -e '.[fuzz]'
	touch $(FUZZ_STAMP)

fuzz: $(FUZZ_STAMP)
	@mkdir -p build/fuzz; set -e; for target in $$($(BIN)/python tests/fuzz/run.py --list); do \
		echo "== fuzz $$target ($(SECONDS) s)"; \
		if ! $(BIN)/python tests/fuzz/run.py $$target -max_total_time=$(SECONDS) \
				-print_final_stats=1 > build/fuzz/$$target.log 2>&1; then \
			tail -n 40 build/fuzz/$$target.log; \
			echo "fuzz $$target: a crash, hang or out-of-memory input (build/fuzz/$$target.log)"; \
			exit 1; \
		fi; \
		grep -E '^(#[0-9]+[[:space:]]+DONE|stat::number_of_executed_units|stat::peak_rss_mb)' \
			build/fuzz/$$target.log; \
	done

# the long runs of docs/fuzzing.md (a million executions per target: hours) at the lowest
# priority, one target after another, then a table; FUZZ_TARGETS="mp4 fba" picks some
FUZZ_TARGETS ?=
fuzz-long: $(FUZZ_STAMP)
	nice -n 19 $(BIN)/python tests/fuzz/run.py --long $(FUZZ_TARGETS)

# ruff over package, benchmarks and tests; mypy --strict over package and benchmarks
lint: $(STAMP)
	BIN=$(BIN) bash .ci/lint

clean:
	rm -rf $(VENV) .venv-pymp4 build mp4fba/web/node_modules
