#!/usr/bin/env bash
# The whole test suite, on a fresh machine: the cargo tests, then the checks that need what
# cargo cannot fetch — the Python package (built by maturin into a virtual environment, with
# numpy and Gymnasium from PyPI) and Python's MCAP readers, and a real browser (Debian's
# Chromium, installed with apt-get when missing and run as root; playwright-core from npm,
# pinned by tests/viewer/package-lock.json).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
work=$root/target/viewer-test

echo "== rustfmt and clippy (every warning is an error)"
cargo fmt --all --check
cargo fmt --manifest-path python/Cargo.toml --check
cargo fmt --manifest-path fuzz/Cargo.toml --check
cargo clippy --workspace --all-targets --release --features liftcell/ros2 -- -D warnings
CARGO_TARGET_DIR="$root/target" cargo clippy --manifest-path python/Cargo.toml --all-targets --release -- -D warnings

echo "== cargo tests (with the ROS 2 feature)"
cargo test --workspace --release --features liftcell/ros2

echo "== a recording to view and export"
cargo build --release -p liftcell --features ros2 --quiet
rm -rf "$work" && mkdir -p "$work/shots"
# Six LIFT episodes of the thesis cell (seed 2019): the first two are held, the rest dropped.
./target/release/liftcell run scenes/lettuce_sim.ron --rollouts 1 --episodes 6 \
  --record "$work/rec" --out "$work/run" --no-checkpoints > /dev/null
./target/release/liftcell view "$work/rec" --out "$work/replay.html"
./target/release/liftcell export "$work/rec" --mcap "$work/rec.mcap"
# Three LIFT episodes of the pick-and-place cell (seed 2019): the third is carried to the crate.
./target/release/liftcell run scenes/lettuce_pick_place.ron --rollouts 1 --episodes 3 \
  --record "$work/arm" --out "$work/arm-run" --no-checkpoints > /dev/null
./target/release/liftcell view "$work/arm" --out "$work/arm.html"
./target/release/liftcell export "$work/arm" --mcap "$work/arm.mcap"

echo "== MCAP read back with the Python mcap and mcap-ros2-support packages"
if [ ! -x "$root/target/venv/bin/python" ]; then
  python3 -m venv "$root/target/venv"
fi
"$root/target/venv/bin/pip" install --quiet --disable-pip-version-check -r tests/viewer/requirements.txt
for rec in rec arm; do
  LIFTCELL_RECORDING="$work/$rec" LIFTCELL_MCAP="$work/$rec.mcap" \
    "$root/target/venv/bin/python" -m pytest -q tests/viewer/test_mcap.py
done

echo "== the Python package (PyO3 via maturin) and its Gymnasium environments"
CARGO_TARGET_DIR="$root/target" "$root/target/venv/bin/pip" install --quiet --disable-pip-version-check ./python
"$root/target/venv/bin/pip" install --quiet --disable-pip-version-check -r python/requirements-test.txt
# The Ray tests start a head and a second node on 127.0.0.1 themselves, and stop them.
"$root/target/venv/bin/python" -m pytest -q python/tests

echo "== ROS 2 against Cyclone DDS, inside a network namespace of the test's own"
"$root/target/venv/bin/pip" install --quiet --disable-pip-version-check -r tests/ros2/requirements.txt
LIFTCELL_BIN="$root/target/release/liftcell" tests/ros2/run.sh "$root/target/venv/bin/python" -m pytest -q tests/ros2

echo "== the replay page in Chromium (headless)"
if ! command -v chromium > /dev/null; then
  if [ "$(id -u)" = 0 ]; then
    (apt-get install -y --no-install-recommends chromium > /dev/null 2>&1 \
      || (apt-get update > /dev/null && apt-get install -y --no-install-recommends chromium > /dev/null))
  else
    echo "Chromium is missing: install Debian's chromium (apt-get install chromium) and run again" >&2
    exit 1
  fi
fi
(cd tests/viewer && npm ci --no-audit --no-fund --silent)
node tests/viewer/browser.mjs "$work/replay.html" "$work/shots"
node tests/viewer/arm.mjs "$work/arm.html" "$work/shots"
# A recording whose strings are markup and script: the page must show them as text only.
rm -rf "$work/hostile"
"$root/target/venv/bin/python" tests/viewer/make_hostile.py "$work/rec" "$work/hostile"
./target/release/liftcell view "$work/hostile" --out "$work/hostile.html"
node tests/viewer/hostile.mjs "$work/hostile.html"
echo "all tests passed"
