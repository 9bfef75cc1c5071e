# a1posture: `make run` builds and evaluates; `make test` runs every test. Both are re-runnable.
PY      ?= python3
VENV    ?= .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
EXTRAS  ?= test,render
CARGO_TEST ?= cargo test --release --workspace --exclude a1posture-python

.PHONY: help run test test-rust test-python build lint bench reference train clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

$(VPY):
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(VPY)
	$(VPY) -m pip install --quiet "maturin>=1.5,<2" numpy "gymnasium>=1.0" pytest matplotlib imageio imageio-ffmpeg tqdm
	touch $(STAMP)

build: $(STAMP)  ## build the extension in release mode into the venv
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH $(VENV)/bin/maturin develop --release --quiet

run: build  ## build, then evaluate on the default task and print the table
	$(VPY) training/evaluate.py --policy baseline $(RUN_ARGS)

test: test-rust test-python  ## every test: cargo tests, then pytest

test-rust:  ## Rust unit and property tests of the core
	$(CARGO_TEST)

test-python: build  ## pytest suites
	$(VPY) -m pytest -q tests

lint: $(STAMP)  ## rustfmt, clippy, ruff
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(VPY) -m pip install --quiet ruff
	$(VPY) -m ruff check python tests training benchmarks tools

bench: build  ## throughput against MuJoCo and PyBullet (installs the bench extra)
	$(VPY) -m pip install --quiet mujoco pybullet
	$(VPY) benchmarks/peers.py

reference: build  ## regenerate the MuJoCo reference trajectories in tests/data
	$(VPY) -m pip install --quiet mujoco
	$(VPY) benchmarks/mujoco_reference.py

train: build  ## train the shipped residual policy (installs the training extra)
	$(VPY) -m pip install --quiet -e ".[training]"
	$(VPY) training/train.py --config training/configs/residual_ppo.yaml

clean:  ## remove build products and the venv
	cargo clean
	rm -rf $(VENV)
