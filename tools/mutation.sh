#!/usr/bin/env bash
# Mutation testing (mutmut 3) of the planning core, the operator-query guard, the
# order runner, the pick sequence and the finger position planner; configured in pyproject.toml [tool.mutmut].
# Slow: minutes per module on two cores; not part of CI.
#
#   tools/mutation.sh                       every configured module
#   tools/mutation.sh service.graph.readonly service.planning.sequence
#   tools/mutation.sh --report              score per module of the last run, no run
#
# Results are kept in mutants/ (git-ignored): a second run only tests what changed.
# Survivors: `mutmut results` lists them, `mutmut show <name>` prints the diff of one.
# A survivor is a change to the code that no test noticed: write a test that fails on
# it, or note why it cannot change behaviour (an equivalent mutant).
# MUTMUT_JOBS (default: the number of cores) sets the parallel workers.
set -euo pipefail
cd "$(dirname "$0")/.."
modules=(
    service.graph.readonly service.planning.stiffness service.planning.sequence
    service.planning.poses service.planning.neighbours service.planning.world_model
    service.planning.feasibility service.planning.placement service.planning.pregrasp
    service.execution.runner service.execution.pick
    service.planning.fingers.checks service.planning.fingers.config service.planning.fingers.draw
    service.planning.fingers.image service.planning.fingers.inputs service.planning.fingers.planner
    service.planning.fingers.results service.planning.fingers.search service.planning.fingers.trigger
)
if [[ "${1:-}" == "--report" ]]; then
    shift
    [[ $# -gt 0 ]] && modules=("$@")
    exec python tools/mutation_report.py "${modules[@]}"
fi
[[ $# -gt 0 ]] && modules=("$@")
names=()
for m in "${modules[@]}"; do names+=("${m}.*"); done
mkdir -p mutants
echo "mutmut run ${names[*]} (log: mutants/mutmut.log)"
mutmut run --max-children "${MUTMUT_JOBS:-$(nproc)}" "${names[@]}" > mutants/mutmut.log 2>&1 \
    || echo "mutmut stopped early: see the end of mutants/mutmut.log"
python tools/mutation_report.py "${modules[@]}"
