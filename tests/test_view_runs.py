"""run_labels: the run of each pose, one function for the figures, the report and the table."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from slameval.output.view import gap_starts, run_labels


@given(st.lists(st.integers(1, 10**9), min_size=0, max_size=60))
def test_run_labels_count_the_gaps_before_each_pose(periods):
    stamps = np.cumsum(np.asarray([0, *periods], dtype=np.int64))
    runs = run_labels(stamps, len(stamps))
    starts = gap_starts(stamps)
    assert runs.dtype == np.int64 and len(runs) == len(stamps)
    assert np.array_equal(runs, np.array([np.count_nonzero(starts <= i) for i in range(len(stamps))]))


def test_run_labels_without_stamps_are_one_run():
    assert np.array_equal(run_labels(None, 4), np.zeros(4, dtype=np.int64))


def test_a_gap_starts_a_new_run():
    stamps = np.array([0, 10, 20, 30, 1000, 1010, 1020], dtype=np.int64)
    assert run_labels(stamps, len(stamps)).tolist() == [0, 0, 0, 0, 1, 1, 1]
