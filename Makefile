# The two commands a newcomer needs (see README.md):
#   make demo   - install what is missing, fetch the real data, run the pipeline on the
#                 embedded default (a synthetic first-person video rendered from real photos)
#   make test   - install what is missing, fetch the data, run fmt, clippy, docs and all tests
#   make test-fast - the everyday tier: fmt, and every test but the driver's whole-pipeline
#                 runs (the stage crates, the CLI and old-map tests; a few minutes warm)
# Both are safe to repeat: finished steps are skipped.

CARGO ?= cargo
export EGOMAP_DATA ?= $(CURDIR)/data

.PHONY: demo test test-fast setup data check-fmt clippy doc unit bench

setup:
	@tools/scripts/setup.sh

data: setup
	@tools/scripts/fetch-data.sh "$(EGOMAP_DATA)"

demo: data
	$(CARGO) run --release -p egomap -- demo

test: data
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps
	$(CARGO) test --workspace --exclude egomap
	# The driver's tests run whole pipelines that use both cores: one at a time.
	$(CARGO) test -p egomap -- --test-threads=1

test-fast: data
	$(CARGO) fmt --all --check
	$(CARGO) test --workspace --exclude egomap
	$(CARGO) test -p egomap --test cli --test old_map

bench: data
	$(CARGO) bench --workspace
