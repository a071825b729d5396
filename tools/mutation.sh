#!/usr/bin/env bash
# Mutation testing (mutmut 3) of the planning core, the operator-query guard, the
# order runner, the pick sequence and the finger position planner; configured in pyproject.toml [tool.mutmut].
# Slow: minutes per module on two cores; not part of CI.
#
#   tools/mutation.sh                       every configured module
#   tools/mutation.sh service.graph.readonly service.planning.sequence
#   tools/mutation.sh --report              score per module of the last run, no run
#   tools/mutation.sh --again [module ...]  only the survivors and the mutants not run yet
#                                           (after tests were added), the others kept
#
# Results are kept in mutants/ (git-ignored). A named module is run whole again (mutmut
# re-tests every mutant it is asked for by name); --again asks only for those that
# survived or have no result yet. A test file added to the selection keeps the kills;
# a changed pytest selection or mutation setting in pyproject.toml resets everything.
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
again=0
if [[ "${1:-}" == "--again" ]]; then
    again=1
    shift
fi
[[ $# -gt 0 ]] && modules=("$@")
names=()
if (( again )); then
    mapfile -t names < <(python tools/mutation_report.py --names "${modules[@]}")
    if (( ${#names[@]} == 0 )); then
        echo "no survivors and nothing left to run"
        exec python tools/mutation_report.py "${modules[@]}"
    fi
else
    for m in "${modules[@]}"; do names+=("${m}.*"); done
fi
mkdir -p mutants
echo "mutmut run ${names[*]} (log: mutants/mutmut.log)"
mutmut run --max-children "${MUTMUT_JOBS:-$(nproc)}" "${names[@]}" > mutants/mutmut.log 2>&1 \
    || echo "mutmut stopped early: see the end of mutants/mutmut.log"
python tools/mutation_report.py "${modules[@]}"
