# a1posture: `make run` builds and evaluates; `make test` runs every test. Both are re-runnable.
PY      ?= python3
VENV    ?= .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-training
POLICY  ?= training/checkpoints/residual_ppo
EXTRAS  ?= test,render
CARGO_TEST ?= cargo test --release --workspace --exclude a1posture-python

.PHONY: help run test test-rust test-python build xvfb lint bench reference train clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

$(VPY):
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(VPY)
	$(VPY) -m pip install --quiet "maturin>=1.5,<2" numpy "gymnasium>=1.0" pytest hypothesis matplotlib imageio imageio-ffmpeg tqdm
	touch $(STAMP)

$(TSTAMP): pyproject.toml | $(STAMP)
	$(VPY) -m pip install --quiet stable-baselines3 torch pyyaml tensorboard rich
	touch $(TSTAMP)

build: $(STAMP)  ## build the extension in release mode into the venv
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH $(VENV)/bin/maturin develop --release --quiet

run: build  ## build, then evaluate the IK controller against the shipped residual policy
	$(VPY) training/evaluate.py --policy baseline --policy $(POLICY) $(RUN_ARGS)

test: test-rust test-python  ## every test: cargo tests, then pytest

test-rust:  ## Rust unit and property tests of the core
	$(CARGO_TEST)

test-python: build xvfb $(TSTAMP)  ## pytest suites (the training smoke tests need the training extra)
	$(VPY) -m pytest -q tests

xvfb:  # the demo's window test runs under Xvfb; without it (and without root) that test skips
	@command -v Xvfb >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb >/dev/null); } || \
	  echo "Xvfb not installed: the demo window test will skip"

lint: $(STAMP)  ## rustfmt, clippy, ruff
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(VPY) -m pip install --quiet ruff
	$(VPY) -m ruff check python tests training benchmarks tools

bench: build  ## throughput, scaling, overhead and memory against MuJoCo and PyBullet (BENCH_ARGS=--quick)
	$(VPY) -m pip install --quiet mujoco pybullet
	$(VPY) benchmarks/throughput.py $(BENCH_ARGS)

reference: build  ## regenerate the MuJoCo reference trajectories in tests/data
	$(VPY) -m pip install --quiet mujoco
	$(VPY) benchmarks/mujoco_reference.py

train: build $(TSTAMP)  ## train the shipped residual policy
	$(VPY) training/train.py --config training/configs/residual_ppo.yaml

clean:  ## remove build products and the venv
	cargo clean
	rm -rf $(VENV)
