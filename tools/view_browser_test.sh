#!/usr/bin/env bash
# The `dyad view` browser tests: headless Chromium loads generated pages and checks the drawn
# joints against dyad's FK (1 mm), the audio elements' time, and each person's colour in a
# screenshot (crates/view/tests/view_browser.rs, driven by tools/view_browser.mjs).
# Installs Debian's chromium when missing (root, apt). `--bench` also runs the measurements
# (10-minute page size and open time, p95 frame time of a 1-minute pair).
# DYAD_VIEW_SHOTS=<dir> keeps the pages and screenshots. With firefox-esr installed the same
# FK and audio-time check also runs in headless Firefox (optional; skipped without it).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then
  echo "== installing chromium (apt-get)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
command -v node >/dev/null || { echo "node is needed (apt-get install nodejs)"; exit 1; }
export DYAD_REQUIRE_BROWSER=1
echo "== browser test: cargo test --workspace --test view_browser"
cargo test --workspace --test view_browser -- --nocapture
if [ "${1:-}" = "--bench" ]; then
  echo "== measurements"
  cargo test --workspace --test view_browser -- --ignored --nocapture measure
fi
