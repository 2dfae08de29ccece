"""Repeated stamps: ``duplicates`` keep (evo), first (the old drop_duplicates) and last (the TUM
scripts' dict), their option declared once, and the TUM benchmark's ATE reproduced with
one-to-one matching, max_dt 0.02 and duplicates last on a reference that repeats stamps."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slameval import SlamevalError, SyncOptions, ape, read_trajectory
from slameval.core.options import OptionError, option_fields
from slameval.formats import DUPLICATES, ReadOptions
from slameval.formats.options import duplicates_mode
from slameval.formats.validation import checked_trajectory


def checked(stamps: list[int], duplicates: str, cov: bool = False):
    """checked_trajectory of poses whose x is their file row, warnings silenced."""
    n = len(stamps)
    p = np.zeros((n, 3))
    p[:, 0] = np.arange(n)
    c = np.arange(n, dtype=float)[:, None, None] * np.eye(3) + np.eye(3) if cov else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return checked_trajectory(p, None, np.array(stamps, dtype=np.int64), "f", lambda r: r + 1,
                                  duplicates=duplicates, position_cov=c)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 12), min_size=1, max_size=40))
def test_first_and_last_keep_what_a_dict_keeps(stamps):
    last: dict[int, int] = {}
    first: dict[int, int] = {}
    for row, s in enumerate(stamps):
        last[s] = row  # the TUM scripts: dict(list) keeps the last line of a stamp
        first.setdefault(s, row)
    for mode, rows in (("last", last), ("first", first)):
        t = checked(stamps, mode, cov=True)
        keys = sorted(rows)
        assert t.stamps_ns.tolist() == keys
        assert t.positions[:, 0].tolist() == [rows[k] for k in keys]
        assert t.position_cov[:, 0, 0].tolist() == [rows[k] + 1.0 for k in keys]  # covariances go along
    kept = checked(stamps, "keep")
    assert sorted(kept.positions[:, 0].tolist()) == list(range(len(stamps)))
    # keep: sorted by stamp, equal stamps in file order
    assert kept.positions[:, 0].tolist() == sorted(range(len(stamps)), key=lambda r: stamps[r])


def test_read_trajectory_modes_and_the_drop_duplicates_alias(tmp_path):
    f = tmp_path / "t.txt"
    f.write_text("1.0 0 0 0 0 0 0 1\n2.0 1 0 0 0 0 0 1\n2.0 2 0 0 0 0 0 1\n2.0 3 0 0 0 0 0 1\n3.0 4 0 0 0 0 0 1\n")
    with pytest.warns(UserWarning, match=r"t.txt:3: 2 pose\(s\) repeat the timestamp before; kept"):
        assert read_trajectory(str(f)).positions[:, 0].tolist() == [0, 1, 2, 3, 4]
    with pytest.warns(UserWarning, match="the last pose of each stamp kept"):
        assert read_trajectory(str(f), duplicates="last").positions[:, 0].tolist() == [0, 3, 4]
    with pytest.warns(UserWarning, match="the first pose of each stamp kept"):
        assert read_trajectory(str(f), duplicates="first").positions[:, 0].tolist() == [0, 1, 4]
    with pytest.raises(SlamevalError, match="read_trajectory has no option 'drop_duplicates'; its options: .*dupli"):
        read_trajectory(str(f), drop_duplicates=True)  # the older name lives on in the CLI and configs only
    assert duplicates_mode(None, True) == duplicates_mode("first", True) == "first"
    with pytest.raises(SlamevalError, match="`drop_duplicates` .* `duplicates` last"):
        duplicates_mode("last", True)
    with pytest.raises(OptionError, match="`duplicates` must be one of keep, first, last"):
        read_trajectory(str(f), duplicates="middle")


def test_the_option_is_declared_once():
    (dup,) = [o for o in option_fields(ReadOptions) if o.name == "duplicates"]
    assert dup.spec.choices == DUPLICATES == ("keep", "first", "last") and dup.default == "keep"
    assert dup.flag == "--duplicates" and "TUM" in dup.spec.help
    assert ReadOptions(duplicates="last").duplicates == "last"
    with pytest.raises(OptionError):
        ReadOptions(duplicates="all")


# ------------------------------------------------------------------------- the TUM benchmark's convention


def tum_ate(gt_path: str, est_path: str, max_difference: float = 0.02) -> tuple[int, float]:
    """evaluate_ate.py's translational RMSE, computed here from its description: each file read
    into a dict {stamp: pose} (the last line of a stamp wins), candidates |a - b| < max_difference
    taken greedily in order of (|a - b|, a, b), each stamp once; positions aligned by the least
    squares rotation and translation (Horn / SVD, no scale)."""
    def read(path: str) -> dict[float, list[float]]:
        rows = [line.replace(",", " ").split() for line in open(path) if line.strip() and line[0] != "#"]
        return dict((float(r[0]), [float(x) for x in r[1:4]]) for r in rows)

    gt, est = read(gt_path), read(est_path)
    ts_gt, ts_est = np.array(sorted(gt)), np.array(sorted(est))
    cand = []
    for b in ts_est:  # a window per estimate stamp: the candidates are the same as over all pairs
        lo, hi = np.searchsorted(ts_gt, [b - 2 * max_difference, b + 2 * max_difference])
        cand += [(abs(a - b), a, b) for a in ts_gt[lo:hi] if abs(a - b) < max_difference]
    cand.sort()
    free_gt, free_est, pairs = set(gt), set(est), []
    for _, a, b in cand:
        if a in free_gt and b in free_est:
            free_gt.remove(a)
            free_est.remove(b)
            pairs.append((a, b))
    pairs.sort()
    data = np.array([gt[a] for a, _ in pairs])
    model = np.array([est[b] for _, b in pairs])
    mc, dc = model - model.mean(axis=0), data - data.mean(axis=0)
    u, _, vt = np.linalg.svd(dc.T @ mc)
    s = np.diag([1.0, 1.0, np.sign(np.linalg.det(u) * np.linalg.det(vt))])
    rot = u @ s @ vt
    err = mc @ rot.T - dc
    return len(pairs), float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))


def write_repeating_reference(tmp_path):
    """A 100 Hz reference that repeats 60 stamps with a pose 5 cm away, and a 30 Hz estimate
    whose stamps are 1 ms after those repeated stamps (so that they pair with them)."""
    rng = np.random.default_rng(11)
    t = np.round(np.arange(1000) * 0.01 + 1311868000.0, 4)
    pos = np.cumsum(rng.normal(size=(1000, 3)) * 0.01, axis=0)
    rows = []
    repeated = set(range(5, 1000, 16)[:60])
    for i in range(1000):
        rows.append(f"{t[i]:.4f} {pos[i, 0]:.6f} {pos[i, 1]:.6f} {pos[i, 2]:.6f} 0 0 0 1")
        if i in repeated:
            p = pos[i] + rng.normal(size=3) * 0.05
            rows.append(f"{t[i]:.4f} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} 0 0 0 1")
    gt = tmp_path / "gt.txt"
    gt.write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(rows) + "\n")
    est_rows = []
    for i in sorted(set(range(1, 1000, 3)) | repeated):
        p = pos[i] + rng.normal(size=3) * 0.01
        est_rows.append((t[i] + (0.001 if i in repeated else 0.004), p))
    est_rows.sort(key=lambda r: r[0])
    est = tmp_path / "est.txt"
    est.write_text("".join(f"{s:.6f} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} 0 0 0 1\n" for s, p in est_rows))
    return str(gt), str(est)


def slameval_ate(gt: str, est: str, duplicates: str) -> tuple[int, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = read_trajectory(gt, duplicates=duplicates)
    res = ape(ref, read_trajectory(est), align="se3", sync=SyncOptions(max_dt=0.02, one_to_one=True))
    return res.stats.n, res.stats.rmse


def test_duplicates_last_gives_the_tum_scripts_ate(tmp_path):
    gt, est = write_repeating_reference(tmp_path)
    n, rmse = tum_ate(gt, est)
    got_n, got = slameval_ate(gt, est, "last")
    assert got_n == n and got == pytest.approx(rmse, rel=1e-9, abs=1e-12)
    # the repeated stamps matter here: keeping all or the first pose gives another ATE
    for mode in ("keep", "first"):
        other = slameval_ate(gt, est, mode)[1]
        assert abs(other - rmse) > 1e-3 * rmse, mode


def test_duplicates_last_on_the_tum_reference_run(shared_data, reference):
    """fr2_desk's ground truth repeats one stamp (1311868229.5760): with duplicates last, the TUM
    benchmark's evaluate_ate.py numbers (its stamps there pair with other ground-truth poses)."""
    case = reference("tum")["cases"]["shared_fr2_desk_ORB"]
    gt = str(shared_data.parent / case["groundtruth_file"])
    est = str(shared_data.parent / case["estimate_file"])
    with pytest.warns(UserWarning, match="1 pose\\(s\\) repeat the timestamp before; dropped"):
        ref = read_trajectory(gt, duplicates="last")
    res = ape(ref, read_trajectory(est), align="se3", sync=SyncOptions(max_dt=0.02, one_to_one=True))
    assert res.stats.n == case["ate"]["n_pairs"]
    for key, value in case["ate"]["trans_m"].items():
        assert getattr(res.stats, key) == pytest.approx(value, rel=1e-9, abs=1e-12)
    assert tum_ate(gt, est) == (case["ate"]["n_pairs"], pytest.approx(case["ate"]["trans_m"]["rmse"], rel=1e-9))
