# The experiment end to end (docs/results.md): ground truth, every trial as its own run
# (collect -> transform -> learn), then Table I and the figures. All numbers live in params.yaml.
# `dvc repro` runs it offline with the local cache (.dvc/cache). `dvc repro --dry --force` lists
# every stage's command in a fresh clone (dvc 3.67's plain `--dry` hashes the dependencies that
# earlier stages have not built yet, and fails on them); plain `--dry` works once the pipeline ran.
#
# A run folder data/runs/dvc-POLICY-ACTIONS-tK is shared by three stages, each owning its own
# subfolders (dvc outputs must not overlap): collect the raw tables and the manifest, transform
# features/aspects, learn the replayed ATG tables. `table` and `figures` depend on whole run
# folders, so they come after all three and re-run when any of them changes; they only reuse
# runs (--reuse-only) and check each run's seed against root_seed.

stages:
  ground_truth:
    cmd: >-
      python -m analyze ground-truth --out data/ground_truth --actions ${ground_truth.actions}
      --seed ${ground_truth.seed} --step-deg ${ground_truth.step_deg}
      --validate ${ground_truth.validate} --quiet
    deps:
      - analyze/truth/aspect_map.py
      - analyze/truth/grasp_grid.py
      - analyze/truth/ground_truth.py
      - analyze/truth/observer.py
      - analyze/truth/refinement.py
      - analyze/truth/regions_plot.py
      - atglab
      - collect
      - transform
    params:
      - ground_truth
    outs:
      - data/ground_truth

  collect:
    matrix:
      policy: ${policies}
      actions: ${action_sets}
      trial: ${trials}
    cmd: >-
      python -m collect --steps ${steps} --seed ${item.trial.seed} --policy ${item.policy}
      --actions ${item.actions.flag}
      --out data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}
      --no-recording --force --quiet
    deps:
      - atglab
      - collect
      - learn
      - transform
    params:
      - steps
    outs:
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/manifest.json
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/experiences
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/wrenches
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/poses
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/checkpoints
      # The rendered frames are ~0.5 MB per action: tracked, not copied into the cache (they
      # are reproducible from the seed).
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/frames:
          cache: false

  transform:
    matrix:
      policy: ${policies}
      actions: ${action_sets}
      trial: ${trials}
    cmd: >-
      python -m transform data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}
      --force
    deps:
      - atglab
      - transform
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/manifest.json
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/frames
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/wrenches
    outs:
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/features
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/aspects

  learn:
    matrix:
      policy: ${policies}
      actions: ${action_sets}
      trial: ${trials}
    cmd: >-
      python -m learn replay
      data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t} --reward meanvar
    deps:
      - atglab
      - learn
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/manifest.json
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/experiences
    outs:
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/atg_nodes
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/atg_edges
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/values
      - data/runs/dvc-${item.policy}-${item.actions.name}-t${item.trial.t}/atg

  table:
    cmd: >-
      python -m analyze table --reuse-only --runs data/runs --prefix dvc --actions orbit
      --trials ${n_trials} --steps ${steps} --every ${every} --root-seed ${root_seed}
      --truth data/ground_truth --out data/results --quiet
    deps:
      - analyze/scores/error_trace.py
      - analyze/scores/model_error.py
      - analyze/paper/table.py
      - analyze/trials/runner.py
      - learn
      - data/ground_truth
      # The ORBIT runs, n_trials per policy (tests/test_analyze_dvc.py checks this list).
      - data/runs/dvc-imsl-orbit-t0
      - data/runs/dvc-imsl-orbit-t1
      - data/runs/dvc-imsl-orbit-t2
      - data/runs/dvc-imsl-orbit-t3
      - data/runs/dvc-imsl-orbit-t4
      - data/runs/dvc-random-orbit-t0
      - data/runs/dvc-random-orbit-t1
      - data/runs/dvc-random-orbit-t2
      - data/runs/dvc-random-orbit-t3
      - data/runs/dvc-random-orbit-t4
    params:
      - n_trials
      - steps
      - every
      - root_seed
    outs:
      - data/results/table_i.md:
          cache: false
      - data/results/table_i.csv:  # also the model_error plot below
          cache: false
      - data/results/model_error.csv:
          cache: false
    metrics:
      - data/results/table_metrics.json:
          cache: false

  figures:
    cmd: >-
      python -m analyze figures --reuse-only --runs data/runs --prefix dvc
      --trials ${n_trials} --steps ${steps} --every ${every} --root-seed ${root_seed}
      --truth data/ground_truth --out data/results --quiet
    deps:
      - analyze/scores/error_trace.py
      - analyze/paper/figures.py
      - analyze/scores/model_error.py
      - analyze/paper/table.py
      - analyze/trials/runner.py
      - learn
      - data/ground_truth
      # ORBIT runs of both policies and ORBIT+GRASP runs of imsl (checked by the same test).
      - data/runs/dvc-imsl-orbit-t0
      - data/runs/dvc-imsl-orbit-t1
      - data/runs/dvc-imsl-orbit-t2
      - data/runs/dvc-imsl-orbit-t3
      - data/runs/dvc-imsl-orbit-t4
      - data/runs/dvc-random-orbit-t0
      - data/runs/dvc-random-orbit-t1
      - data/runs/dvc-random-orbit-t2
      - data/runs/dvc-random-orbit-t3
      - data/runs/dvc-random-orbit-t4
      - data/runs/dvc-imsl-orbit-grasp-t0
      - data/runs/dvc-imsl-orbit-grasp-t1
      - data/runs/dvc-imsl-orbit-grasp-t2
      - data/runs/dvc-imsl-orbit-grasp-t3
      - data/runs/dvc-imsl-orbit-grasp-t4
    params:
      - n_trials
      - steps
      - every
      - root_seed
    outs:
      - data/results/fig2_q_heatmaps.png:
          cache: false
      - data/results/fig3_log_reward.png:
          cache: false
      - data/results/fig4_orbit_vs_grasp.png:
          cache: false
      - data/results/fig5_model_error.png:
          cache: false

# `dvc plots show`: Table I's means as a curve, and the figures as images.
plots:
  - model_error:
      x: actions
      y:
        data/results/table_i.csv: [imsl_mean, random_mean]
      title: Model error (rad) after |A| actions, mean over trials
      x_label: actions executed |A|
      y_label: model error (rad)
  - data/results/fig2_q_heatmaps.png
  - data/results/fig3_log_reward.png
  - data/results/fig4_orbit_vs_grasp.png
  - data/results/fig5_model_error.png
