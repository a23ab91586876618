#!/usr/bin/env bash
# Mutation testing of a chosen area (slow, not in CI; docs/testing.md has the last figures).
#
#   scripts/mutation.sh "controllers.*"                  # every mutant of controllers/
#   scripts/mutation.sh "graspsim.qp.*" "graspsim.contact_memory.*"
#
# The arguments are mutmut's mutant-name patterns (fnmatch: module path, then the function);
# pyproject.toml's [tool.mutmut] says what is mutated and which fast tests run against each
# mutant. Runs `mutmut run` on one child process (MUTMUT_CHILDREN to change it) in mutants/
# (git-ignored; mutants already decided by an earlier run are not re-run unless their code or
# tests changed), then prints, per module of the area, the mutants killed, survived, with no
# covering test and other (timeout, suspicious, not checked), and the score killed / (killed +
# survived). `mutmut results` lists the survivors, `mutmut show NAME` prints one's diff.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -eq 0 ]; then
    echo "usage: scripts/mutation.sh PATTERN... (for example \"controllers.*\")" >&2
    exit 2
fi
score="$(
    cat <<'EOF'
import fnmatch
import re
import sys
from collections import Counter, defaultdict

patterns = sys.argv[1:]
counts: dict[str, Counter] = defaultdict(Counter)
for line in sys.stdin:
    name, _, status = line.strip().rpartition(": ")
    if not name or not any(fnmatch.fnmatch(name, pattern) for pattern in patterns):
        continue
    module = re.split(r"\.x[_ǁ]", name, maxsplit=1)[0]
    kind = status if status in ("killed", "survived", "no tests") else "other"
    counts[module][kind] += 1
    counts["all"][kind] += 1
print(f"\n{'module':<44} {'killed':>7} {'survived':>8} {'no test':>8} {'other':>6} {'score':>7}")
for module in sorted(counts, key=lambda m: (m == "all", m)):
    c = counts[module]
    run = c["killed"] + c["survived"]
    score = f"{100 * c['killed'] / run:.1f} %" if run else "-"
    print(
        f"{module:<44} {c['killed']:>7} {c['survived']:>8} {c['no tests']:>8} {c['other']:>6}"
        f" {score:>7}"
    )
EOF
)"
mutmut run --max-children "${MUTMUT_CHILDREN:-1}" "$@"
mutmut results --all true | python -c "$score" "$@"
