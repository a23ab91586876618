#!/usr/bin/env bash
# Regenerates requirements/ci.lock, the pinned set CI installs (.ci/run): every transitive version
# of the project's dependencies and its `test` extra, resolved from pyproject.toml for CPython 3.11
# on x86-64 Linux (the CI machine) whatever machine runs this. Versions already in the lock are
# kept; pass --upgrade (all) or --upgrade-package NAME (one) to move them. Needs uv: pip install uv
set -euo pipefail
cd "$(dirname "$0")/.."
uv pip compile pyproject.toml --extra test \
    --python-version 3.11 --python-platform x86_64-unknown-linux-gnu \
    --custom-compile-command "scripts/lock.sh" \
    -o requirements/ci.lock "$@"
