#!/usr/bin/env bash
# The lead's end-of-session run (docs/benchmarks.md "End of session N"): every issue-9 target's
# bench against an old tree, in one go, on a machine with nothing else running.
#   bench/quiet_run.sh OLD_TREE [OUT_DIR]
# OLD_TREE: a read-only `git archive <commit> | tar -x` of the tree to compare with (e.g. main at
# the last landing).  Each bench's output goes to OUT_DIR/<name>.log (default ./artifacts/quiet).
set -euo pipefail
cd "$(dirname "$0")/.."
old=${1:?usage: bench/quiet_run.sh OLD_TREE [OUT_DIR]}
out=${2:-artifacts/quiet}
[ -d "$old/faced" ] || { echo "quiet_run: $old has no faced/ (a git archive of the old tree?)" >&2; exit 2; }
mkdir -p "$out"
py=.venv/bin/python
run() {                                    # run NAME ARGS...: one bench, timed, its output kept
  local name=$1; shift
  echo "== $(date -u +%H:%M:%S) $name: $py $* (load $(cut -d' ' -f1-3 /proc/loadavg))"
  { time "$py" "$@"; } > "$out/$name.log" 2>&1 || echo "   $name FAILED (see $out/$name.log)"
  tail -n 3 "$out/$name.log" | sed 's/^/   /'
}
run retarget        -m bench.retarget --against "$old"
run retarget-instr  -m bench.retarget --quick --against "$old" --instructions
run startup         -m bench.startup
run fidelity        -m bench.fidelity --channels
run gaze            -m bench.fidelity --gaze
run core            -m bench.core --quick
run process         -m bench.process --against "$old"
run capture         -m bench.capture --mediapipe-check --quick --against "$old"
echo "== $(date -u +%H:%M:%S) done; outputs in $out"
