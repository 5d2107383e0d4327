"""One builder of an `experiences` row, with one meaning of `converged` (the controller's)."""

import numpy as np
import pyarrow as pa

from atglab.schemas import EXPERIENCES
from bench.standin import make_standin, rollout
from learn import Learner, LearnerConfig, Selection, Update, experience_row


def test_a_row_has_exactly_the_experiences_columns() -> None:
    sel = Selection("ORBIT", np.array([0.5]), "coverage")
    row = experience_row("r", 3, sel, "a", "b", Update(0.25, 0.5), (1.0, 1.5), False, (1, 0, 0.1))
    assert list(row) == EXPERIENCES.names
    table = pa.Table.from_pylist([row], schema=EXPERIENCES)  # the types fit the schema
    assert table.to_pylist()[0] | {"rho": [0.5], "centre": [1.0, 0.0, 0.1]} == row
    assert row["converged"] is False  # the caller's controller flag, kept as given


def test_the_standin_logs_the_controllers_converged_not_the_learners() -> None:
    aspect, env = make_standin(0)
    learner = Learner(LearnerConfig(), actions=("ORBIT",), seed=0)
    table = rollout(learner, env, aspect, 5)
    assert not learner.converged()  # Algorithm 1 has not stopped after five actions ...
    assert all(table.column("converged").to_pylist())  # ... yet every stand-in move completed
