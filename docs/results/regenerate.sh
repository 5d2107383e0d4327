#!/usr/bin/env bash
# Regenerates every table and figure that README.md and docs/ publish, with the commands of
# docs/results.md, and copies them to docs/results/ and docs/img/. Runs, ground truth, the model
# library and identification folders that exist already (under data/) are reused.
#
#   docs/results/regenerate.sh [STEP...]     (from the repository root; default: every step)
#   steps: truth orbit grasp lift figures objects library identify lift_identify plan surprise turn
#   PYTHON (default: python) and WORKERS (runs at once, default: 1) are read from the environment.
set -euo pipefail
cd "$(dirname "$0")/../.."

PY=${PYTHON:-python}
WORKERS=${WORKERS:-1}
RES=docs/results
OBJECTS="ARcube ARcube-mirror ARcube-sparse ARbox ARslab"

say() { echo "regenerate: $(date +%T) $*" >&2; }
run() {
    say "$*"
    "$@"
}
complete_run() { # RUN_DIR STEPS: a complete run of that budget
    grep -qs '"status": "complete"' "$1/manifest.json" && grep -qs "\"steps\": $2," "$1/manifest.json"
}
trial_seeds() { # ROOT TRIALS: Table I's trial seeds of that root seed, one a line
    "$PY" -m analyze seeds --root-seed "$1" --trials "$2" | grep -o 'seed: [0-9]*}' | tr -dc '0-9\n'
}

# Ground truth with ORBIT and GRASP (the ORBIT tables read only its ORBIT edges).
truth() {
    if grep -qs '"GRASP"' data/ground_truth/summary.json; then
        say "data/ground_truth exists"
    else
        run "$PY" -m analyze ground-truth --out data/ground_truth --quiet
    fi
}

# Table I, ORBIT, root seeds 0 and 1 (20 runs each, collected unless they exist).
orbit() {
    for r in 0 1; do
        run "$PY" -m analyze table --trials 10 --steps 500 --imsl-steps 1000 --root-seed "$r" \
            --workers "$WORKERS" --prefix "w$r" --out "data/results/root$r" --quiet
        cp "data/results/root$r/table_i.md" "$RES/orbit_table_root$r.md"
        cp "data/results/root$r/table_i.csv" "$RES/orbit_table_root$r.csv"
        cp "data/results/root$r/table_metrics.json" "$RES/orbit_metrics_root$r.json"
    done
    cp data/results/root0/forward_model.png docs/img/results/forward_model.png
}

# ORBIT+GRASP, root seeds 0 and 1, 400 actions, and which transitions each run found.
grasp() {
    for r in 0 1; do
        run "$PY" -m analyze table --actions orbit,grasp --trials 10 --steps 400 --root-seed "$r" \
            --workers "$WORKERS" --prefix "g$r" --out "data/results/grasp$r" --quiet
        cp "data/results/grasp$r/table_i.md" "$RES/orbit_grasp_table_root$r.md"
        cp "data/results/grasp$r/table_i.csv" "$RES/orbit_grasp_table_root$r.csv"
        cp "data/results/grasp$r/table_metrics.json" "$RES/orbit_grasp_metrics_root$r.json"
    done
    run "$PY" -m lab completeness data/runs/g0-*-t* data/runs/g1-*-t* --steps 400 \
        --csv "$RES/orbit_grasp_completeness.csv"
}

lift_runs() { # ROOT TRIALS NAME: imsl and random 1000-action lift runs on Table I's trial seeds
    # of ROOT, data/runs/NAME with NAME a printf format of the policy and the trial, WORKERS at once,
    # each unless it is complete
    local k=0 s p out
    for s in $(trial_seeds "$1" "$2"); do
        for p in imsl random; do
            # shellcheck disable=SC2059 # the format is the caller's
            out="data/runs/$(printf "$3" "$p" "$k")"
            complete_run "$out" 1000 || echo "--seed $s --policy $p --out $out"
        done
        k=$((k + 1))
    done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m collect --steps 1000 \
        --actions orbit,grasp,lift,place --no-recording --force --quiet
}

# ORBIT+GRASP+LIFT+PLACE (docs/learner.md, Lift and place), root seeds 0 and 1: ten 1000-action
# trials per policy on Table I's trial seeds, WORKERS at once, scored against the lift truth;
# then both policies on the offline lift world.
LIFT_TRUTH=data/ground_truth/ARcube-orbit-grasp-lift-place
lift() {
    # An existing lift truth is kept only if built on the defaults (analyze.truth.cache's rule).
    if "$PY" -c 'import sys; from analyze.truth.cache import find_truth; sys.exit(find_truth(
            "ARcube", ("ORBIT", "GRASP", "LIFT", "PLACE")) is None)'; then
        say "$LIFT_TRUTH exists"
    else
        run "$PY" -m analyze ground-truth --actions orbit,grasp,lift,place --out "$LIFT_TRUTH" \
            --quiet
    fi
    local r
    for r in 0 1; do
        lift_runs "$r" 10 "l$r-%s-orbit-grasp-lift-place-t%d"
        # The per-run sections (every missing transition by name) would drown the log.
        run "$PY" -m analyze score data/runs/l$r-*-orbit-grasp-lift-place-t* --truth "$LIFT_TRUTH" \
            --every 250 --quiet --csv "$RES/lift_trials_root$r.csv" \
            --summary "$RES/lift_trials_root$r.md" >/dev/null
    done
    # The same policies on the offline lift world, on seeds disjoint from the simulator's.
    run "$PY" -m lab lift-offline --truth "$LIFT_TRUTH" --seeds 20 --first-seed 1000 --budget 2000 \
        --workers "$WORKERS" --out "$RES/lift_offline.md" --quiet >/dev/null
}

# Figs. 2-5 from the root-seed-0 runs of the steps above, and Fig. 4 over the three action sets.
figures() {
    local lifted=() # the lift step's runs; without them the figure over the action sets is skipped
    shopt -s nullglob
    lifted=(data/runs/l0-*-orbit-grasp-lift-place-t*)
    shopt -u nullglob
    rm -f data/results/figs/fig4_action_sets.png # copied below only if drawn now
    run "$PY" -m analyze figures data/runs/w0-imsl-orbit-t* data/runs/w0-random-orbit-t* \
        data/runs/g0-imsl-orbit-grasp-t* data/runs/g0-random-orbit-grasp-t* \
        ${lifted[@]+"${lifted[@]}"} --steps 400 --out data/results/figs --quiet
    for f in fig2_q_heatmaps fig3_log_reward fig4_orbit_vs_grasp fig5_model_error \
        fig4_action_sets; do
        if [ -f "data/results/figs/$f.png" ]; then
            cp "data/results/figs/$f.png" "docs/img/results/$f.png"
        fi
    done
}

# Every catalogue object's ground truth (the ARcube's is the truth step's) side by side: the
# tables and the aspect-region figure of docs/objects.md.
objects() {
    truth
    for name in $OBJECTS; do
        if [ "$name" = ARcube ] || grep -qs '"GRASP"' "data/ground_truth/$name/summary.json"; then
            continue
        fi
        run "$PY" -m analyze ground-truth --object "$name" --quiet
    done
    run "$PY" -m analyze objects-report --out docs/img/objects >/dev/null
}

# The identification library: ten 500-action imsl ORBIT+GRASP runs per object, and its rings
# checked against the poses.
library() {
    for name in $OBJECTS; do
        for k in 0 1 2 3 4 5 6 7 8 9; do
            out="data/runs/$name-imsl-orbit-grasp-seed$k"
            if complete_run "$out" 500; then
                continue
            fi
            run "$PY" -m collect --steps 500 --object "$name" --no-recording --seed "$k" \
                --out "$out" --force --quiet
        done
    done
    run "$PY" -m learn library data/runs/*-imsl-orbit-grasp-seed[0-9] --out data/models
    run "$PY" -m lab ring-widths data/runs/*-imsl-orbit-grasp-seed[0-9] --models data/models \
        --out "$RES/ring_widths_10run.md"
}

# Identification episodes, identify seeds 0-9 (folders data/identify/sS-main, -swap, -box,
# -random), the pooled table of docs/objects.md and the seed-1 figures.
identify_one() { # LIBRARY FOLDER ARGS...: one identify command unless its folder has its summary
    local models=$1 out=$2
    shift 2
    if [ -f "$out/summary.json" ]; then
        say "$out exists"
        return
    fi
    run "$PY" -m use identify --models "$models" "$@" --no-recording --quiet --out "$out"
}
identify() {
    for s in 0 1 2 3 4 5 6 7 8 9; do
        d="data/identify/s$s"
        identify_one data/models "$d-main" --episodes 50 --policy infogain --monitor 4 --seed "$s"
        identify_one data/models "$d-swap" --episodes 30 --policy infogain --monitor 4 --swap --seed "$s"
        if [ "$s" -le 4 ]; then
            identify_one data/models "$d-box" --objects ARcube ARbox --actions orbit --episodes 20 \
                --policy infogain --seed "$s"
        fi
        if [ "$s" = 1 ] || [ "$s" = 3 ]; then
            identify_one data/models "$d-random" --episodes 50 --policy random --seed "$s"
        fi
    done
    run "$PY" -m use identify-report --root data/identify --folders s1-main s1-random s1-swap \
        s1-box --out docs/img/identify
    say "python -m analyze sql \"\$(cat $RES/identify_seeds.sql)\" > $RES/identify_seeds.md"
    "$PY" -m analyze sql --max-rows 20 "$(cat "$RES/identify_seeds.sql")" >"$RES/identify_seeds.md"
}

# Identification with LIFT and PLACE (docs/objects.md, *LIFT and PLACE*): three 1000-action imsl
# lift runs per catalogue object on root seed 0's trial seeds, WORKERS at once, pooled by `learn
# library`; identify seeds 0-4 x 50 episodes with the lift set, with ORBIT+GRASP on the same
# library, and the random policy with the lift set.
lift_identify() {
    local o k s out
    for o in $OBJECTS; do
        k=0
        for s in $(trial_seeds 0 3); do
            out="data/runs/lift-$o-t$k"
            complete_run "$out" 1000 || echo "--object $o --seed $s --out $out"
            k=$((k + 1))
        done
    done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m collect --steps 1000 \
        --actions orbit,grasp,lift,place --no-recording --force --quiet
    [ -f data/models-lift/ARslab/model.json ] ||
        run "$PY" -m learn library data/runs/lift-*-t[0-2] --out data/models-lift
    for s in 0 1 2 3 4; do
        for out in lift liftog liftrandom; do
            [ -f "data/identify/s$s-$out/summary.json" ] && continue
            case $out in
            lift) echo "--actions orbit,grasp,lift,place --seed $s --out data/identify/s$s-$out" ;;
            liftog) echo "--actions orbit,grasp --seed $s --out data/identify/s$s-$out" ;;
            liftrandom) echo "--policy random --actions orbit,grasp,lift,place --seed $s --out data/identify/s$s-$out" ;;
            esac
        done
    done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m use identify --models data/models-lift \
        --episodes 50 --no-recording --quiet
    say "python -m analyze sql \"\$(cat $RES/identify_lift.sql)\" > $RES/identify_lift.md"
    "$PY" -m analyze sql --max-rows 20 "$(cat "$RES/identify_lift.sql")" >"$RES/identify_lift.md"
}

# Planning against the learning budget (docs/planning.md): per root seed r, three imsl and three
# random ORBIT+GRASP runs of 500 actions on Table I's trial seeds (prefix pR), pooled at each
# learning budget; the ground truth as the oracle's library; every goal x 20 episodes of seed r,
# and random actions on the same episodes; WORKERS planning folders at once.
PLAN_BUDGETS="25 50 100 200 300 500"
PLAN_GOALS=("aspect=ARtag:2 ARtag:4" "aspect=ARtag:1 ARtag:2 ARtag:4"
    "aspect=ARtag:3 ARtag:0 ARtag:4" "tag=3" "single-face" "single-face & tag=0" "held"
    "held-single-face" "held & tag=2" "held & tag=0")
goal_folder() { # GOAL: its folder name, e.g. held-tag-2 for "held & tag=2"
    echo "$1" | tr -cs 'A-Za-z0-9' '-' | sed 's/-$//'
}
plan_goals() { # LIBRARY ROOT NAME [ARGS]: `use plan` arguments for every goal not yet planned
    local g out
    for g in "${PLAN_GOALS[@]}"; do
        out="data/plan-budget/$3/$(goal_folder "$g")"
        # No trailing blank: xargs -L takes a line ending in one as continued on the next.
        [ -f "$out/summary.json" ] || echo "--models $1 --goal \"$g\" --seed $2 --out $out${4:+ $4}"
    done
}
plan_runs() { # ROOT [POLICY...]: the plan step's runs of that root seed (default: imsl and
    # random), WORKERS at once
    local root=$1 k=0 s p out policies
    shift
    policies=("$@")
    [ ${#policies[@]} -gt 0 ] || policies=(imsl random)
    for s in $(trial_seeds "$root" 3); do
        for p in "${policies[@]}"; do
            out="data/runs/p$root-$p-orbit-grasp-t$k"
            complete_run "$out" 500 || echo "--seed $s --policy $p --out $out"
        done
        k=$((k + 1))
    done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m collect --steps 500 --no-recording --force \
        --quiet
}
plan() {
    truth
    run "$PY" -m analyze truth-model --out data/models-truth --quiet
    local r p n runs
    for r in 0 1; do
        plan_runs "$r"
        for p in imsl random; do
            for n in $PLAN_BUDGETS; do
                runs=(data/runs/p$r-$p-orbit-grasp-t[0-2])
                [ -f "data/models-plan/p$r-$p-$n/ARcube/model.json" ] ||
                    run "$PY" -m learn library "${runs[@]}" --budget "$n" \
                        --out "data/models-plan/p$r-$p-$n"
            done
        done
        {
            plan_goals data/models-truth "$r" "p$r-truth"
            # Random actions until the goal: the baseline without a model, on the same episodes.
            plan_goals "data/models-plan/p$r-imsl-500" "$r" "p$r-actions" "--planner random"
            for p in imsl random; do
                for n in $PLAN_BUDGETS; do
                    plan_goals "data/models-plan/p$r-$p-$n" "$r" "p$r-$p-$n"
                done
            done
        } | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m use plan --episodes 20 --budget 10 --quiet ||
            say "use plan refused a goal (below): analyze plan-budget counts a goal no aspect of" \
                "the library satisfies as failed in every episode, and stops on any other gap"
    done
    run "$PY" -m analyze plan-budget data/plan-budget/*/* --out data/results/plan-budget
    cp data/results/plan-budget/plan_budget{.csv,_goals.csv,.json} "$RES/"
    cp data/results/plan-budget/plan_budget.png docs/img/results/plan_budget.png
}

# Surprise and correction (docs/planning.md): per root seed r, a library of the plan step's three
# 500-action imsl runs and three of the ARcube-mirror (the look-alike) on the same trial seeds;
# every goal of the plan step x 20 episodes of seed r on the ARcube, nudged or swapped for the
# mirror (the goals the mirror has) after action 0 or 1, without and with the correction;
# WORKERS folders at once.
SURPRISE_DISTURBANCES="nudge@0 nudge@1 swap:ARcube-mirror@0 swap:ARcube-mirror@1"
has_goal() { # LIBRARY OBJECT GOAL: some aspect of the object's model satisfies the goal
    "$PY" -c 'import sys; from pathlib import Path; from analyze.paper.plan_budget import expresses
sys.exit(0 if expresses(Path(sys.argv[1]), sys.argv[2], sys.argv[3]) else 1)' "$@"
}
surprise() {
    local r k s d t g out name goals mirrored
    for r in 0 1; do
        plan_runs "$r" imsl
        k=0
        for s in $(trial_seeds "$r" 3); do
            out="data/runs/s$r-mirror-t$k"
            complete_run "$out" 500 || echo "--seed $s --out $out"
            k=$((k + 1))
        done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m collect --steps 500 --object ARcube-mirror \
            --no-recording --force --quiet
        [ -f "data/models-surprise/s$r/ARcube-mirror/model.json" ] ||
            run "$PY" -m learn library data/runs/p$r-imsl-orbit-grasp-t[0-2] \
                data/runs/s$r-mirror-t[0-2] --out "data/models-surprise/s$r"
        # A swap measures only the goals the look-alike has (its corners read otherwise).
        mirrored=()
        for g in "${PLAN_GOALS[@]}"; do
            if has_goal "data/models-surprise/s$r" ARcube-mirror "$g"; then mirrored+=("$g"); fi
        done
        for d in $SURPRISE_DISTURBANCES; do
            for t in off cusum; do
                name="r$r-${d%%[:@]*}-at${d##*@}-$t"
                goals=("${PLAN_GOALS[@]}")
                [ "${d%%[:@]*}" = swap ] && goals=("${mirrored[@]}")
                for g in "${goals[@]}"; do
                    out="data/plan-surprise/$name-$(goal_folder "$g")"
                    [ -f "$out/summary.json" ] ||
                        echo "--disturb $d --surprise $t --goal \"$g\" --out $out"
                done
            done
        done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m use plan --models "data/models-surprise/s$r" \
            --object ARcube --episodes 20 --budget 10 --seed "$r" --no-recording --quiet
    done
    "$PY" -c 'from pathlib import Path; from use.plan import refresh_plan_views as r
r(Path("data/atg.duckdb"), Path("data/plan-surprise"))'
    say "python -m analyze sql \"\$(cat $RES/plan_surprise.sql)\" > $RES/plan_surprise.md"
    "$PY" -m analyze sql --max-rows 40 "$(cat "$RES/plan_surprise.sql")" >"$RES/plan_surprise.md"
    say "python -m analyze sql \"\$(cat $RES/plan_surprise_nats.sql)\" > $RES/plan_surprise_nats.md"
    "$PY" -m analyze sql --max-rows 40 "$(cat "$RES/plan_surprise_nats.sql")" \
        >"$RES/plan_surprise_nats.md"
}

# Planning to turn the cube over (docs/planning.md, *Turning the cube over*): per root seed r,
# three imsl and three random runs of 1000 actions with LIFT and PLACE on Table I's trial seeds of
# r (prefix tR), pooled per policy; each goal top=N x 20 episodes of seed r, budget 15, planned on
# both libraries and on the lift truth (the oracle), and random actions on the same episodes.
TURN_GOALS="0 1 2 3 5"
turn() {
    local r p g out oracle=data/models-truth-lift/ARcube/model.json
    # The oracle's library: the lift truth's model (the truth built on first use, as the lift
    # step does), built again when the truth is newer, and its plans made again when older.
    [ "$oracle" -nt "$LIFT_TRUTH/summary.json" ] ||
        run "$PY" -m analyze truth-model --actions orbit,grasp,lift,place \
            --out data/models-truth-lift --quiet
    for r in 0 1; do
        lift_runs "$r" 3 "t$r-%s-lift-t%d"
        for p in imsl random; do
            [ -f "data/models-turn/t$r-$p/ARcube/model.json" ] ||
                run "$PY" -m learn library data/runs/t$r-$p-lift-t[0-2] --out "data/models-turn/t$r-$p"
        done
        for g in $TURN_GOALS; do
            for p in imsl random truth actions; do
                out=data/plan-turn/r$r-$p-top$g/summary.json
                if [ -f "$out" ] && { [ "$p" != truth ] || [ "$out" -nt "$oracle" ]; }; then
                    continue
                fi
                if [ "$p" = actions ]; then
                    echo "--models data/models-turn/t$r-imsl --planner random --goal top=$g --out data/plan-turn/r$r-$p-top$g"
                elif [ "$p" = truth ]; then
                    echo "--models data/models-truth-lift --planner value --goal top=$g --out data/plan-turn/r$r-$p-top$g"
                else
                    echo "--models data/models-turn/t$r-$p --planner value --goal top=$g --out data/plan-turn/r$r-$p-top$g"
                fi
            done
        done | xargs -r -t -L 1 -P "$WORKERS" "$PY" -m use plan --actions orbit,grasp,lift,place \
            --episodes 20 --budget 15 --seed "$r" --no-recording --quiet
    done
    # The plan_episodes view over data/plan-turn, whichever planning folders were written last.
    "$PY" -c 'from pathlib import Path; from use.plan import refresh_plan_views as r
r(Path("data/atg.duckdb"), Path("data/plan-turn"))'
    say "python -m analyze sql \"\$(cat $RES/plan_turn.sql)\" > $RES/plan_turn.md"
    "$PY" -m analyze sql --max-rows 40 "$(cat "$RES/plan_turn.sql")" >"$RES/plan_turn.md"
}

steps=("$@")
if [ ${#steps[@]} -eq 0 ]; then
    steps=(truth orbit grasp lift figures objects library identify lift_identify plan surprise turn)
fi
for step in "${steps[@]}"; do
    case $step in
    truth | orbit | grasp | lift | figures | objects | library | identify | lift_identify | plan | surprise | turn) "$step" ;;
    *)
        echo "regenerate: error: unknown step '$step' (truth orbit grasp lift figures objects library identify lift_identify plan surprise turn)" >&2
        exit 2
        ;;
    esac
done
say "done: ${steps[*]}"
