# Quick start:  make demo   (set up + run the gait study on its defaults)
#               make test   (set up + run the whole test suite: cargo + pytest)
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.aanlab-installed
SOURCES := $(shell find crates python -name '*.rs' -o -name '*.py' -o -name 'Cargo.toml' 2>/dev/null) pyproject.toml Cargo.toml

.PHONY: setup demo test test-rust test-python bench mutants clean

setup: $(STAMP)

$(STAMP): $(SOURCES)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: setup
	$(VENV)/bin/aanlab gait study --out out/gait-study

test: setup test-rust test-python

test-rust:
	cargo test --workspace --release
	cargo build -p aanlab-core --no-default-features --release

test-python: setup
	$(PY) -m pytest -q

bench: setup
	cargo bench -p aanlab-core
	$(VENV)/bin/aanlab bench

# Mutation testing of the two safety supervisors (issue 11, item 6): every fault check must be
# caught by a test when cargo-mutants breaks it. Slow (one incremental build per mutant, ~10 s on
# 2 cores, about 45 min in all); not part of `test` nor of CI. Installs cargo-mutants if it is
# missing. All three runs are made; the target fails if any mutant survived. The runs use the
# `mutants` cargo profile (unoptimised, incremental: see Cargo.toml) and, per mutant, run only the
# fault test binaries named below; the results land in mutants.out/{gait,elbow,hybrid-aan}/mutants.out/ (outcomes.json, caught.txt,
# missed.txt, unviable.txt, timeout.txt). Mutants known to be equivalent are excluded, with the
# reason, in .cargo/mutants.toml.
#   GAIT_SUPERVISOR       the gait supervisor's file (every function in it is mutated)
#   ELBOW_SUPERVISOR      the file holding the elbow supervisor; when it moves to its own file
#                         (e.g. crates/aanlab-core/src/elbow/supervisor.rs), set this and, if the
#                         whole file is the supervisor, ELBOW_SUPERVISOR_RE to '.'
#   ELBOW_SUPERVISOR_RE   regex on the mutant names (they contain the function's path) selecting
#                         the supervisor's functions in that file
GAIT_SUPERVISOR     ?= crates/aanlab-core/src/safety.rs
GAIT_SUPERVISOR_TESTS ?= --test gait_supervisor_faults
ELBOW_SUPERVISOR    ?= crates/aanlab-core/src/elbow/supervisor.rs
ELBOW_SUPERVISOR_RE ?= ElbowController::(check_inputs|latch)
ELBOW_SUPERVISOR_TESTS ?= --test elbow_supervisor_faults
#   HYBRID_AAN / HYBRID_AAN_RE  the device path of the hybrid AAN (L-Eq 17-23: the off-diagonal
#                         bound rho and the damping coupling), a safety bound outside the supervisors
HYBRID_AAN          ?= crates/aanlab-core/src/gait/hybrid_aan.rs
HYBRID_AAN_RE       ?= HybridAan::device_gains
HYBRID_AAN_TESTS    ?= --test hybrid_aan_bounds
MUTANTS_JOBS        ?= 1
MUTANTS_FLAGS       ?= --profile mutants --jobs $(MUTANTS_JOBS) --no-shuffle

mutants:
	command -v cargo-mutants >/dev/null || cargo install cargo-mutants --locked
	status=0; \
	cargo mutants -p aanlab-core $(MUTANTS_FLAGS) --file $(GAIT_SUPERVISOR) \
		--output mutants.out/gait -- $(GAIT_SUPERVISOR_TESTS) || status=1; \
	cargo mutants -p aanlab-core $(MUTANTS_FLAGS) --file $(ELBOW_SUPERVISOR) --re '$(ELBOW_SUPERVISOR_RE)' \
		--output mutants.out/elbow -- $(ELBOW_SUPERVISOR_TESTS) || status=1; \
	cargo mutants -p aanlab-core $(MUTANTS_FLAGS) --file $(HYBRID_AAN) --re '$(HYBRID_AAN_RE)' \
		--output mutants.out/hybrid-aan -- $(HYBRID_AAN_TESTS) || status=1; \
	exit $$status

clean:
	rm -rf $(VENV) target out
