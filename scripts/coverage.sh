#!/usr/bin/env bash
# Branch coverage of the default suite (slow, not in CI; docs/testing.md has the last figures).
#
#   scripts/coverage.sh                   # the default suite under coverage
#   scripts/coverage.sh --shuffle 4711    # any pytest arguments: shuffled, one file, -m slow...
#
# The configuration is pyproject.toml's [tool.coverage.*]: branch coverage, the suite's Python
# subprocesses and its batches' worker processes measured too, one data file per process in
# out/coverage/, combined here. Prints the report per file, then one line per group:
#   core         graspsim/ + controllers/ without the batch and media library
#   library      the batch, command-line and media library (graspsim/batch, graspsim/cli,
#                graspsim/media, files, recording, render) and the commands (experiments/)
# and writes out/coverage/html/. Exits with the suite's status (the report is printed anyway).
set -uo pipefail
cd "$(dirname "$0")/.."
out="$PWD/out/coverage"
mkdir -p "$out"
rm -f "$out"/.coverage "$out"/.coverage.*
export COVERAGE_FILE="$out/.coverage"

python -m coverage run -m pytest "$@"
status=$?
# A process killed while saving (the tests that kill a batch) leaves a file that is not a
# coverage database: combine warns and keeps it; it is dropped after the warning.
python -m coverage combine -q || exit 1
rm -f "$out"/.coverage.*

library="graspsim/batch/*,graspsim/cli/*,graspsim/media/*,graspsim/files.py,graspsim/recording.py"
library="$library,graspsim/render.py"
python -m coverage report --skip-covered
python -m coverage html -q -d "$out/html"
total() { python -m coverage report --format=total "$@"; }
echo
echo "branch coverage (lines and branches), $(date +%F):"
echo "  controllers/                          $(total --include='controllers/*') %"
echo "  graspsim/                             $(total --include='graspsim/*') %"
echo "  experiments/                          $(total --include='experiments/*') %"
echo "  core: graspsim/ + controllers/,"
echo "        without the library below       $(total --include='graspsim/*,controllers/*' \
    --omit="$library") %"
echo "  library: batch, media, experiments/   $(total --include="$library,experiments/*") %"
exit "$status"
