# Parameters of the dvc pipeline (dvc.yaml; docs/results.md).
#
# The per-trial seeds are derived from root_seed once and listed here, because dvc cannot compute
# them: regenerate the `root_seed` and `trials` entries with
#     python -m analyze seeds --root-seed N --trials K
# and keep n_trials = K. `table` and `figures` check every run's seed against root_seed again
# (and tests/test_analyze_dvc.py checks this file), so a hand-edited seed fails loudly.
# Changing the number of trials also means listing the new run folders under the deps of the
# table and figures stages in dvc.yaml (the test names any that are missing).

steps: 500  # actions per run (the step budget)
every: 50  # Table I checkpoint spacing: 50, 100, ..., 500

policies: [imsl, random]
action_sets:  # name: in run folder names; flag: python -m collect --actions
  - {name: orbit, flag: orbit}
  - {name: orbit-grasp, flag: "orbit,grasp"}

n_trials: 5
root_seed: 0
trials:  # python -m analyze seeds --root-seed 0 --trials 5
  - {t: 0, seed: 3757552657}
  - {t: 1, seed: 673228719}
  - {t: 2, seed: 3241444873}
  - {t: 3, seed: 3685993406}
  - {t: 4, seed: 1216546553}

ground_truth:
  actions: "orbit,grasp"  # covers both action sets; Table I uses its ORBIT edges
  seed: 0
  step_deg: 2.0
  validate: 100
