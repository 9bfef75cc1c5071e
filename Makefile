# a1posture: `make run` builds and evaluates; `make test` runs every test; `make lint` checks the
# style. All are re-runnable. Python packages come from pyproject.toml (tools/requirements.py).
PY      ?= python3
VENV    ?= .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
TSTAMP  := $(VENV)/.installed-training
RSTAMP  := $(VENV)/.installed-rl
BSTAMP  := $(VENV)/.installed-bench
OSTAMP  := $(VENV)/.installed-onnx
MSTAMP  := $(VENV)/.installed-mujoco
POLICY  ?= training/checkpoints/residual_ppo
EXTRAS  ?= test,render,dev
# Random episodes of the rapier-beside-MuJoCo part of `make run` (besides the 9 named ones).
MUJOCO_EPISODES ?= 8
CARGO_TEST ?= cargo test --release --workspace --exclude a1posture-python
REQS    := $(VPY) tools/requirements.py
# The wheel's own venv for RLlib: the built wheel and its rllib + test extras only, installed
# with no Rust toolchain on PATH (what a Ray worker node gets).
WVENV   ?= .venv-rllib
WPY     := $(WVENV)/bin/python
NOCARGO := env PATH=$(abspath $(WVENV))/bin:/usr/local/bin:/usr/bin:/bin HOME=$(HOME)
# rsl_rl gets a wheel venv of its own: its pins and ray's are resolved apart.
RVENV   ?= .venv-rsl-rl
RPY     := $(RVENV)/bin/python
RNOCARGO := env PATH=$(abspath $(RVENV))/bin:/usr/local/bin:/usr/bin:/bin HOME=$(HOME)

.PHONY: help run test test-rust test-python test-rllib test-rsl-rl wheel bench-rllib vendor-check build xvfb lint lint-rust lint-python stubtest bench reference train train-seeds onnx clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

$(VPY):
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -c "import tomllib" 2>/dev/null || $(VPY) -m pip install --quiet tomli

# The build requirements, the dependencies and the extras in EXTRAS, as pyproject.toml lists them.
$(STAMP): pyproject.toml tools/requirements.py | $(VPY)
	$(REQS) $(EXTRAS) > $(VENV)/requirements.txt
	$(VPY) -m pip install --quiet -r $(VENV)/requirements.txt
	touch $@

$(VENV)/.installed-%: pyproject.toml tools/requirements.py | $(STAMP)
	$(REQS) $* > $@.txt
	$(VPY) -m pip install --quiet -r $@.txt
	touch $@

build: $(STAMP)  ## build the extension in release mode into the venv
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH $(VENV)/bin/maturin develop --release --quiet

run: build $(MSTAMP)  ## build, evaluate the IK controller, the feedback controller and the shipped residuals, nominal and robust; then the IK controller, the feedback controller and the shipped residual in rapier and MuJoCo side by side
	$(VPY) training/evaluate.py --policy baseline --policy feedback --policy $(POLICY) \
	    --policy training/checkpoints/residual_ppo_nominal --conditions nominal robust $(RUN_ARGS)
	$(VPY) training/evaluate.py --engine rapier mujoco --policy baseline --policy feedback --policy $(POLICY) \
	    --episodes $(MUJOCO_EPISODES) --conditions nominal --json runs/eval/engines.json --plot runs/eval/engines.png

test: vendor-check test-rust test-python test-rllib test-rsl-rl  ## every test: the vendor check, cargo tests, pytest, then RLlib and rsl_rl from the wheel

test-rust:  ## Rust unit and property tests of the core
	$(CARGO_TEST)

vendor-check:  ## vendor/rapier3d = the crates.io release + vendor/*.patch (fetches it with cargo)
	$(PY) tools/vendor_check.py

test-python: build xvfb $(TSTAMP) $(RSTAMP) $(OSTAMP) $(MSTAMP)  ## pytest suites (with the training extra, the rl extra's torchrl and skrl, the onnx and the mujoco extras)
	$(VPY) -m pytest -q tests

wheel: $(STAMP)  ## the abi3 wheel (maturin build --release) into dist/
	rm -f dist/a1posture-*.whl
	VIRTUAL_ENV=$(abspath $(VENV)) PATH=$(abspath $(VENV))/bin:$$PATH $(VENV)/bin/maturin build --release --quiet --out dist

$(WPY):
	$(PY) -m venv $(WVENV)
	$(NOCARGO) $(WPY) -m pip install --quiet --upgrade pip

# The venv gets the wheel just built (reinstalled on every run) and the extras it declares.
test-rllib: wheel | $(WPY)  ## RLlib on a local Ray cluster (2 runners x 32 envs), in the wheel's own venv
	$(NOCARGO) $(WPY) -m pip install --quiet "$$(ls dist/a1posture-*.whl)[rllib,test,training]"
	$(NOCARGO) $(WPY) -m pip install --quiet --force-reinstall --no-deps "$$(ls dist/a1posture-*.whl)"
	cd $(WVENV) && A1POSTURE_FROM_WHEEL=1 $(NOCARGO) $(abspath $(WPY)) -m pytest -q -p no:cacheprovider \
	    --rootdir=$(abspath .) $(abspath tests/test_rllib.py)

$(RPY):
	$(PY) -m venv $(RVENV)
	$(RNOCARGO) $(RPY) -m pip install --quiet --upgrade pip

# rsl_rl's OnPolicyRunner from the wheel (with its rsl_rl, test and onnx extras), in its own venv.
test-rsl-rl: wheel | $(RPY)  ## rsl_rl's OnPolicyRunner on the native batch, in a wheel venv of its own
	$(RNOCARGO) $(RPY) -m pip install --quiet "$$(ls dist/a1posture-*.whl)[rsl_rl,test,onnx]"
	$(RNOCARGO) $(RPY) -m pip install --quiet --force-reinstall --no-deps "$$(ls dist/a1posture-*.whl)"
	cd $(RVENV) && A1POSTURE_FROM_WHEEL=1 $(RNOCARGO) $(abspath $(RPY)) -m pytest -q -p no:cacheprovider \
	    --rootdir=$(abspath .) $(abspath tests/test_rsl_rl.py)

bench-rllib: test-rllib  ## RLlib (1 and 2 env runners) beside SB3: env steps/s sampled and trained
	$(NOCARGO) $(WPY) benchmarks/rllib_throughput.py $(BENCH_ARGS)

xvfb:  # the demo's window test runs under Xvfb; without it (and without root) that test skips
	@command -v Xvfb >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq xvfb >/dev/null); } || \
	  echo "Xvfb not installed: the demo window test will skip"

lint: lint-rust lint-python stubtest  ## every style check, as CI runs it: rustfmt, clippy, ruff, stubtest

lint-rust:  ## cargo fmt --check, clippy with warnings as errors
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --release -- -D warnings

lint-python: $(STAMP)  ## ruff over the Python sources, tests, scripts and tools
	$(VPY) -m ruff check python tests training benchmarks tools

stubtest: build  ## python/a1posture/_native.pyi against the built module (mypy.stubtest)
	$(VPY) -m mypy.stubtest a1posture._native --allowlist python/stubtest-allowlist.txt

bench: build $(BSTAMP) $(TSTAMP)  ## throughput, scaling, overhead and memory against MuJoCo and PyBullet (BENCH_ARGS=--quick); the training loop's profile
	$(VPY) benchmarks/throughput.py $(BENCH_ARGS)
	$(VPY) benchmarks/train_loop.py

reference: build $(BSTAMP)  ## regenerate the MuJoCo reference trajectories in tests/data
	$(VPY) benchmarks/mujoco_reference.py

train: build $(TSTAMP) $(OSTAMP)  ## train the shipped residual policy (9 min of learning), then export it as ONNX
	$(VPY) training/train.py --config training/configs/residual_ppo.yaml --ship
	$(VPY) training/export_onnx.py training/checkpoints/residual_ppo

train-seeds: build $(TSTAMP) $(OSTAMP)  ## train seeds 0 1 2 of the residual, compare them, ship the median one
	$(VPY) training/seeds.py --config training/configs/residual_ppo.yaml --seeds 0 1 2 --ship
	$(VPY) training/export_onnx.py training/checkpoints/residual_ppo

onnx: build $(OSTAMP)  ## export the shipped policy as ONNX with its deployment metadata ($(POLICY)/policy.onnx)
	$(VPY) training/export_onnx.py $(POLICY)

clean:  ## remove build products and the venv
	cargo clean
	rm -rf $(VENV) $(WVENV) $(RVENV) dist
