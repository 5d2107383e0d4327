"""Coverage: Latin hypercube batches per (aspect, action type)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from learn._actions import action_spaces
from learn._coverage import Coverage

SPACES = action_spaces()


def _batches(cov, aspect, action, batch, count):
    return [np.array([cov.next(aspect, action) for _ in range(batch)]) for _ in range(count)]


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 24), st.sampled_from(["ORBIT", "GRASP"]), st.integers(0, 2**32 - 1))
def test_every_batch_has_one_point_per_stratum_per_dimension(batch, action, seed):
    cov = Coverage(seed, SPACES, batch)
    space = SPACES[action]
    for points in _batches(cov, "ARtag:0", action, batch, 3):  # the first and two renewals
        strata = np.floor(space.to_unit(points) * batch).astype(int)
        for dim in range(space.dim):
            assert sorted(strata[:, dim]) == list(range(batch))
        assert np.all(points >= space.low) and np.all(points < space.high)


def test_renewed_batches_differ_and_streams_are_seeded():
    a = _batches(Coverage(7, SPACES, 8), "ARtag:0", "ORBIT", 8, 2)
    b = _batches(Coverage(7, SPACES, 8), "ARtag:0", "ORBIT", 8, 2)
    c = _batches(Coverage(8, SPACES, 8), "ARtag:0", "ORBIT", 8, 2)
    np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    assert not np.array_equal(a[0], a[1])  # a renewal is a fresh design, not a repeat
    assert not np.array_equal(a[0], c[0])  # negative twin: another seed, other samples


def test_streams_do_not_depend_on_discovery_order():
    first = Coverage(3, SPACES, 4)
    later = Coverage(3, SPACES, 4)
    later.next("ARtag:1", "ORBIT")
    later.next("ARtag:1", "GRASP")
    np.testing.assert_array_equal(first.next("ARtag:0", "ORBIT"), later.next("ARtag:0", "ORBIT"))
    assert not np.array_equal(first.next("ARtag:2", "ORBIT"), first.next("ARtag:0", "ORBIT"))


def test_release_has_no_parameters():
    assert Coverage(0, SPACES, 4).next("ARtag:0 | grasp", "RELEASE").shape == (0,)


def test_a_late_batch_takes_over_aligned_and_keeps_the_sequence_and_its_strata():
    space = SPACES["ORBIT"]
    plain = Coverage(5, SPACES, 8, "sobol")
    late = Coverage(5, SPACES, 8, "sobol", late_batch=32, late_after=32)
    sizes, points = [], []
    for _ in range(4 + 2):  # four batches of 8, then two of 32
        batch = late.remaining("ARtag:0", "ORBIT")
        sizes.append(len(batch))
        points += [late.next("ARtag:0", "ORBIT") for _ in range(len(batch))]
    assert sizes == [8, 8, 8, 8, 32, 32]
    # The same Sobol sequence, only drawn in other blocks: every point as the plain one's.
    same = [plain.next("ARtag:0", "ORBIT") for _ in range(len(points))]
    np.testing.assert_array_equal(np.array(points), np.array(same))
    # Each late batch is an aligned block of the sequence: one point per stratum of 32.
    for k in (32, 64):
        strata = np.floor(space.to_unit(np.array(points[k : k + 32])) * 32).astype(int)
        assert sorted(strata[:, 0]) == list(range(32))


def test_a_late_batch_must_stay_aligned():
    import pytest

    with pytest.raises(ValueError, match="multiple"):
        Coverage(0, SPACES, 8, "sobol", late_batch=16, late_after=24)
    with pytest.raises(ValueError, match="power of 2"):
        Coverage(0, SPACES, 8, "sobol", late_batch=12, late_after=48)


def test_extending_a_batch_keeps_the_sequence_and_strata_of_the_aligned_block():
    space = SPACES["ORBIT"]
    plain = Coverage(7, SPACES, 8, "sobol")
    grown = Coverage(7, SPACES, 8, "sobol")
    points = [grown.take("ARtag:0", "ORBIT", 0) for _ in range(3)]
    grown.extend("ARtag:0", "ORBIT", 32)
    assert len(grown.remaining("ARtag:0", "ORBIT")) == 29  # drawn on to 32, none lost
    points += [grown.take("ARtag:0", "ORBIT", 28 - i) for i in range(29)]  # any order
    assert len(grown.remaining("ARtag:0", "ORBIT")) == 8  # spent: a fresh batch of 8 ...
    grown.extend("ARtag:0", "ORBIT", 32)
    assert len(grown.remaining("ARtag:0", "ORBIT")) == 32  # ... drawn on to the next block
    strata = np.floor(space.to_unit(np.array(points)) * 32).astype(int)
    assert sorted(strata[:, 0]) == list(range(32))
    same = [plain.next("ARtag:0", "ORBIT") for _ in range(32)]
    assert sorted(map(float, np.array(points)[:, 0])) == sorted(map(float, np.array(same)[:, 0]))
    aligned = Coverage(7, SPACES, 32, "sobol")
    aligned.extend("ARtag:0", "ORBIT", 32)  # a batch that is already a whole block
    assert len(aligned.remaining("ARtag:0", "ORBIT")) == 32
