"""Slab decomposition: the cost balance and the time-based weighting (parsph.parallel.decompose)."""
import numpy as np
import pytest

from parsph.parallel.decompose import SUB, Slabs, time_factors


def slabs(nranks, ncol=400):
    return Slabs(nranks, 0, 0.0, SUB * 1.0, ncol * 1.0)  # column width 1


def test_balance_splits_the_cost_evenly():
    s = slabs(4)
    hist = np.ones(s.ncol)
    s.balance(hist)
    shares = [hist[s.cuts[r]:s.cuts[r + 1]].sum() for r in range(4)]
    assert max(shares) - min(shares) <= 1.0


def test_time_factors_are_seconds_per_unit_cost():
    k = time_factors([3.0, 1.0], [100.0, 100.0])
    assert np.allclose(k, [0.03, 0.01])
    # a rank without particles has no measurement: the others' mean
    k = time_factors([2.0, 0.0, 4.0], [100.0, 0.0, 100.0])
    assert np.allclose(k, [0.02, 0.03, 0.04])


def _iterate(s, hist, seconds, rounds, step=1.0, overhead=(0.0, 0.0), noise=0.0, gate=1.0):
    """Measure (seconds(owner, column) per unit cost, plus a fixed overhead per rank, times a
    seeded relative noise), weigh, rebalance when max / mean time > gate; the cut after each round."""
    rng = np.random.default_rng(7)
    cuts = []
    for _ in range(rounds):
        owner = np.searchsorted(s.cuts[1:-1], np.arange(s.ncol), side="right")
        t = hist * seconds(owner, np.arange(s.ncol))
        busy = [(t[owner == r].sum() + overhead[r]) * (1.0 + noise * rng.standard_normal()) for r in range(s.nranks)]
        cost = [hist[owner == r].sum() for r in range(s.nranks)]
        if max(busy) / (sum(busy) / len(busy)) > gate:
            s.balance(hist * time_factors(busy, cost)[owner], step=step)
        cuts.append(int(s.cuts[1]))
    return cuts


@pytest.mark.parametrize("ratio", [1.0, 1.5, 3.0])
def test_time_balance_converges_for_a_slow_rank(ratio):
    """Rank 0 runs `ratio` x slower per particle (a slower node): from the even split of a uniform
    cost the cut moves towards the equal-time split 1 / (1 + ratio) without overshooting it and
    reaches it to a column in a few rebalances."""
    s = slabs(2)
    hist = np.ones(s.ncol)
    s.balance(hist)
    cuts = _iterate(s, hist, lambda owner, col: np.where(owner == 0, ratio, 1.0), 6)
    goal = s.ncol / (1.0 + ratio)
    assert all(c >= goal - 1 for c in cuts)  # from above, never past the goal
    assert abs(cuts[-1] - goal) <= 1.0, cuts


def test_time_balance_converges_for_a_dear_region():
    """Columns 0..99 cost 3x per particle (dense fluid over a structure, say) on any rank: the
    particle-count split (200) leaves rank 0 at 400 time units against 200; equal time is the cut
    at 100. Each rank's factor averages its cheap and dear columns, so the cut approaches 100 from
    above, never past it, the imbalance (max / mean time) within the default 1.1 after 3
    rebalances, within 1.025 after 6."""
    s = slabs(2)
    hist = np.ones(s.ncol)
    s.balance(hist)
    assert s.cuts[1] == 200
    t = hist * np.where(np.arange(s.ncol) < 100, 3.0, 1.0)
    cuts = _iterate(s, hist, lambda owner, col: np.where(col < 100, 3.0, 1.0), 6)
    imbalance = [max(t[:c].sum(), t[c:].sum()) / (t.sum() / 2) for c in cuts]
    assert all(a > b for a, b in zip(cuts, cuts[1:])) and cuts[-1] >= 100, cuts
    assert imbalance[2] <= 1.1 and imbalance[5] <= 1.025, (cuts, imbalance)


def test_half_steps_converge_with_an_overhead_and_damp_the_noise():
    """A slow rank (4x) whose time includes a fixed overhead (Python, kernel launches: 30 % of a
    rank's time at the even split, about what the 2D smoke case shows): half moves (the time
    balance's) approach the equal-time cut monotonically from the even split. With 10 % noise on
    the measured times and the 1.1 gate, they keep the cut's scatter about half that of full
    moves: why the balance moves half way (on the smoke case with full moves the final cut
    scattered between runs, 58 to 592 particles on the slow rank)."""
    ratio, a = 4.0, 86.0  # rank time = ratio_r (a + cost)
    seconds = lambda owner, col: np.where(owner == 1, ratio, 1.0)
    overhead = (a, ratio * a)
    goal = (ratio * (a + 400.0) - a) / (1.0 + ratio)  # equal time: a + c = ratio (a + 400 - c)
    half = _iterate(_even(), np.ones(400), seconds, 40, 0.5, overhead)
    assert all(b >= c for b, c in zip(half[1:], half)) and abs(half[-1] - goal) <= 3.0, (half, goal)
    spread = {}
    for step in (1.0, 0.5):
        cuts = _iterate(_even(), np.ones(400), seconds, 80, step, overhead, noise=0.1, gate=1.1)[30:]
        assert abs(np.mean(cuts) - goal) < 10.0, (step, np.mean(cuts), goal)
        spread[step] = np.std(cuts)
    assert spread[0.5] < 0.7 * spread[1.0], spread


def _even():
    s = slabs(2)
    s.balance(np.ones(s.ncol))
    return s


def test_weighted_balance_keeps_every_slab_one_list_radius_wide():
    s = slabs(2, ncol=40)
    hist = np.ones(s.ncol)
    s.balance(hist * np.where(np.arange(s.ncol) < 20, 1000.0, 1.0))  # rank 0's columns 1000x dearer
    assert s.cuts[1] >= SUB and s.ncol - s.cuts[1] >= SUB


def test_time_balance_on_four_ranks_narrows_only_the_slow_one():
    """4 ranks, rank 2 twice as slow per particle: half moves shrink its slab, the others grow
    evenly, and the predicted times end within 5 % of each other."""
    s = slabs(4)
    hist = np.ones(s.ncol)
    s.balance(hist)
    assert list(np.diff(s.cuts)) == [100] * 4
    slow = lambda owner: np.where(owner == 2, 2.0, 1.0)
    for _ in range(30):
        owner = np.searchsorted(s.cuts[1:-1], np.arange(s.ncol), side="right")
        busy = [(hist * slow(owner))[owner == r].sum() for r in range(4)]
        cost = [hist[owner == r].sum() for r in range(4)]
        if max(busy) / np.mean(busy) > 1.02:
            s.balance(hist * time_factors(busy, cost)[owner], step=0.5)
    width = np.diff(s.cuts)
    owner = np.searchsorted(s.cuts[1:-1], np.arange(s.ncol), side="right")
    busy = np.array([(hist * slow(owner))[owner == r].sum() for r in range(4)])
    assert width[2] < min(width[[0, 1, 3]]) and busy.max() / busy.mean() < 1.05, (width, busy)
    assert abs(width[2] - 400 / 7) <= 4  # equal time: 2 w2 = w, 3 w + w2 = 400


def test_cuts_keep_out_of_kept_ranges():
    """A mirror clamp's band (Slabs.keep_together) is never split: the balanced cut of a uniform
    histogram at 0.5 moves to the nearer end of [0.45, 0.6], and to the other end when the nearer
    one would leave a slab narrower than SUB columns."""
    s = Slabs(2, 0, 0.0, 0.1, 1.0)  # 80 columns of 0.0125
    hist = np.ones(s.ncol)
    s.balance(hist)
    assert s.cuts[1] == 40
    s.keep_together(0.45, 0.6)  # columns 36..48
    s.balance(hist)
    assert s.cuts[1] == 36  # 0.45: nearer than 49
    owner = s.owner(np.array([0.4501, 0.5, 0.5999]))
    assert len(set(owner)) == 1
    t = Slabs(2, 0, 0.0, 0.1, 1.0)
    t.keep_together(0.0, 0.55)  # columns 0..44: the low end would leave rank 0 no columns
    t.balance(hist)
    assert t.cuts[1] == 45
