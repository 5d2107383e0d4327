"""Development aids: studies that chose the learner's design, kept runnable, not the product.

`python -m lab COMMAND`: the default learner against the paper's and random on the geometric
stand-in (`compare`), on the offline world built from the ground truth (`offline`) and on real
simulator runs (`rules`); `forward-limits` (what sampling designs and edge estimators can do for
the forward model, on the offline world), `aspect-survey` (the aspects around the cube; its
simulator-truth helpers serve the perception tests), `ring-widths` (the aspect rings' arc widths
against the runs' poses, docs/objects.md). Every study draws its variants from one registry
(`lab.variants.VARIANTS`) and its p-values from `analyze.paper.stats.welch_p`. This package sits
above every stage: it may import any of them, and nothing in the product imports it.
"""

import atglab  # noqa: F401  (first: it pins the BLAS kernels before numpy loads)
