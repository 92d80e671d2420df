#!/usr/bin/env python3
"""Independent reference values for src/stats/ (the audit statistics) and tests/it/stats.rs.

Every constant those tests pin was printed by this script: scipy, statsmodels, numpy and
scikit-learn compute the statistics; the seeded ones (bootstrap, permutation) replay dossier's
documented draw order with the pure-Python ChaCha20 of rng_reference.py, so a bootstrap interval
is recomputed here with sklearn's roc_auc_score on each resample and numpy's percentile.

    pip install numpy scipy statsmodels scikit-learn
    python3 tests/reference/stats_reference.py          # all sections
    python3 tests/reference/stats_reference.py welch    # one section

The tests never run this script; they hold its output as constants, or (`precision_cases`,
`crossing_cases`: random cases with their results) read the JSON files it writes beside it."""
import itertools
import json
import math
import os
import sys

import numpy as np
from scipy import stats
from sklearn.metrics import roc_auc_score
from statsmodels.stats.proportion import proportion_confint

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rng_reference import Rng  # noqa: E402


def r(x):
    return repr(float(x))


def quantiles():
    xs = [1, 2, 4, 8, 16, 32, 64]
    print("numpy.quantile:", [r(v) for v in np.quantile(xs, [0.025, 0.5, 0.975, 0.3, 1.0, 0.0])])
    print("numpy.std ddof=1:", r(np.std([2, 4, 4, 4, 5, 5, 7, 9], ddof=1)))


def quantile_summary():
    # The `quantiles` audit kind and `dossier stats quantiles` (numpy's default, linear).
    xs = [3.1, 0.4, 2.2, 9.7, 5.5, 1.0, 7.3, 4.4]
    print("quantiles q05 q25 q50 q75 q95:", [r(v) for v in np.quantile(xs, [0.05, 0.25, 0.5, 0.75, 0.95])])
    print("quantiles q10 q90:", [r(v) for v in np.quantile(xs, [0.1, 0.9])])
    print("quantiles of one value:", [r(v) for v in np.quantile([2.5], [0.05, 0.5, 0.95])])


def wilson():
    for k, n, level in [(18, 20, 0.95), (5, 20, 0.95), (0, 7, 0.95), (3, 11, 0.9)]:
        lo, hi = proportion_confint(k, n, round(1 - level, 12), method="wilson")
        print(f"wilson {k}/{n} level {level}:", r(lo), r(hi))


def mcnemar():
    for b, c in [(2, 0), (3, 1), (12, 1), (15, 0), (40, 86), (50, 77), (60, 90), (100, 130)]:
        print(f"mcnemar b={b} c={c}:", r(stats.binomtest(min(b, c), b + c, 0.5).pvalue))


GATE_A = [75.6, 76.0, 70.4, 64.4, 76.8]
GATE_B = [52.4, 58.0, 63.2]


def welch():
    t = stats.ttest_ind(GATE_A, GATE_B, equal_var=False)
    print("welch t, p, df:", r(t.statistic), r(t.pvalue), r(t.df))
    print("sd_a, sd_b, mean_a:", r(np.std(GATE_A, ddof=1)), r(np.std(GATE_B, ddof=1)), r(np.mean(GATE_A)))


def stouffer():
    s = stats.combine_pvalues([0.01, 0.2, 0.3, 0.04], method="stouffer")
    print("stouffer z, p:", r(s.statistic), r(s.pvalue))


# The fixed AUC example with ties (tests/it/stats.rs): losses, lower is member-like.
MEMBERS = [0.12, 0.30, 0.30, 0.05, 0.41, 0.22, 0.30, 0.18, 0.09, 0.27, 0.33, 0.15]
NONMEMBERS = [0.30, 0.44, 0.52, 0.27, 0.61, 0.38, 0.30, 0.47, 0.22, 0.58]


def auc_of(members, nonmembers, lower_is_member):
    y = [1] * len(members) + [0] * len(nonmembers)
    s = np.array(members + nonmembers, dtype=float)
    return roc_auc_score(y, -s if lower_is_member else s)


def bootstrap(members, nonmembers, lower_is_member, resamples, seed, level):
    """dossier's stratified bootstrap: resample r uses ChaCha20 stream r of the seed, drawing
    len(members) member indices with Lemire's method, then len(nonmembers) non-member ones."""
    aucs = []
    for rep in range(resamples):
        rng = Rng(seed, rep)
        m = [members[rng.below(len(members))] for _ in members]
        n = [nonmembers[rng.below(len(nonmembers))] for _ in nonmembers]
        aucs.append(auc_of(m, n, lower_is_member))
    tail = (1 - level) / 2
    return np.quantile(aucs, [tail, 1 - tail])


def permutation(members, nonmembers, lower_is_member, permutations, seed):
    """Permutation r takes rng.sample_indices(pool, len(members)) of stream r as members."""
    pool = members + nonmembers
    obs = auc_of(members, nonmembers, lower_is_member)
    aucs = []
    for rep in range(permutations):
        idx = Rng(seed, rep).sample_indices(len(pool), len(members))
        chosen = set(idx)
        m = [pool[i] for i in idx]
        n = [pool[i] for i in range(len(pool)) if i not in chosen]
        aucs.append(auc_of(m, n, lower_is_member))
    # Compare as dossier does, exactly: AUCs here are rationals with one denominator.
    pairs = len(members) * len(nonmembers)
    at_least = sum(1 for a in aucs if round(a * pairs * 2) >= round(obs * pairs * 2))
    return obs, (1 + at_least) / (permutations + 1), np.quantile(aucs, [0.025, 0.975])


def auc():
    print("roc_auc_score (lower is member):", r(auc_of(MEMBERS, NONMEMBERS, True)))
    print("roc_auc_score (higher is member):", r(auc_of(MEMBERS, NONMEMBERS, False)))
    lo, hi = bootstrap(MEMBERS, NONMEMBERS, True, 200, 7, 0.95)
    print("bootstrap 200 seed 7 level 0.95:", r(lo), r(hi))
    lo, hi = bootstrap(MEMBERS, NONMEMBERS, True, 150, 11, 0.9)
    print("bootstrap 150 seed 11 level 0.9:", r(lo), r(hi))
    obs, p, (blo, bhi) = permutation(MEMBERS, NONMEMBERS, True, 199, 3)
    print("permutation 199 seed 3: auc, p, band:", r(obs), r(p), r(blo), r(bhi))


def conformal_scores(replicas, candidate):
    """The conformal joint test: candidate standardized by all K replicas, replica i by the other K - 1
    (leave-one-out), sample SDs, sup-norm; p = (1 + #{replica scores >= candidate's})/(K + 1)."""
    R = np.array(replicas, dtype=float)
    k = len(R)
    loo = []
    for i in range(k):
        others = np.delete(R, i, axis=0)
        loo.append(np.max(np.abs((R[i] - others.mean(0)) / others.std(0, ddof=1))))
    score = np.max(np.abs((np.array(candidate) - R.mean(0)) / R.std(0, ddof=1)))
    p = (1 + sum(1 for s in loo if s >= score)) / (k + 1)
    return loo, score, p


# 19 replicas of 3 coordinates (BRANCH divergence, |log mem/null|, |AUC - null|), spread
# deterministically (a Weyl sequence), as in the paper's K = 19 fleet.
FLEET = [[round(1.8 + 0.1 * ((i * 0.618034) % 1), 6), round(0.2 * ((i * 0.414214) % 1), 6),
          round(0.05 * ((i * 0.732051) % 1), 6)] for i in range(19)]


def conformal():
    print("fleet:", json.dumps(FLEET))
    for cand in ([4.0, 1.54, 0.34], [1.85, 0.1, 0.02]):
        loo, score, p = conformal_scores(FLEET, cand)
        print(f"candidate {cand}: score", r(score), "p", r(p))
    print("replica scores:", json.dumps([float(x) for x in loo]))


HERE = os.path.dirname(os.path.abspath(__file__))


def write_cases(name, cases):
    """Stores random cases with their reference results as tests/reference/NAME.json, which the
    Rust tests read (inputs are rounded to 4 decimals so that they parse exactly)."""
    path = os.path.join(HERE, f"{name}.json")
    with open(path, "w") as f:
        json.dump(cases, f, indent=None, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(cases)} cases to {os.path.relpath(path)}")


def precision_at_k(scores, positives, k, lower_is_positive):
    """Precision at k by numpy: a stable argsort (most positive-like first, ties in index
    order); the tie range by enumerating every choice of flagged items in the tie group."""
    s = np.array(scores, dtype=float)
    order = np.argsort(s if lower_is_positive else -s, kind="stable")
    flagged = order[:k]
    is_pos = np.isin(np.arange(len(s)), np.array(positives, dtype=int))
    hits = int(is_pos[flagged].sum())
    cut = s[order[k - 1]]
    if k < len(s) and s[order[k]] == cut:
        group = np.flatnonzero(s == cut)
        above = [i for i in flagged if s[i] != cut]
        base = int(is_pos[above].sum())
        inside = k - len(above)
        counts = [base + int(is_pos[list(c)].sum()) for c in itertools.combinations(group, inside)]
        tied, lo, hi = len(group), min(counts), max(counts)
    else:
        tied, lo, hi = 0, hits, hits
    return {"precision": hits / k, "hits": hits, "flagged": [int(i) for i in flagged], "tied": tied,
            "precision_min": lo / k, "precision_max": hi / k}


def precision_cases():
    # By hand (src/stats/precision.rs): 0.9 0.8 0.8 0.8 0.1, positives {1, 4}, k = 2.
    print("precision by hand:", precision_at_k([0.9, 0.8, 0.8, 0.8, 0.1], [1, 4], 2, False))
    gen = np.random.default_rng(20261216)
    cases = []
    for c in range(60):
        n = int(gen.integers(3, 40))
        if c % 3 == 2:  # continuous scores: ties are rare
            scores = [round(float(x), 4) for x in gen.normal(size=n)]
        else:  # few levels: many ties, kept small enough to enumerate
            levels = max(2, n // 3)
            scores = [float(x) / 4 for x in gen.integers(0, levels, size=n)]
        positives = [int(i) for i in gen.permutation(n)[: int(gen.integers(0, n + 1))]]
        k = int(gen.integers(1, n + 1))
        lower = bool(gen.integers(0, 2))
        cases.append({"scores": scores, "positives": positives, "k": k, "lower_is_positive": lower,
                      "want": precision_at_k(scores, positives, k, lower)})
    write_cases("precision_cases", cases)


def first_crossing(curve, steps):
    d0 = curve[0]
    if d0 == 0:
        return None, "starts at the threshold"
    for j in range(1, len(curve)):
        prev, here = curve[j - 1], curve[j]
        if here == 0 or (here > 0) != (d0 > 0):
            x0, x1 = steps[j - 1], steps[j]
            return x0 + (x1 - x0) * prev / (prev - here), None
    return None, "never crosses"


def mean_curve(d, mag, rows, threshold):
    """mean over `rows` of d at each step minus the threshold, summed in row order as dossier
    does (numpy's pairwise sum could differ in the last bit and flip a sign at 0); a value
    within (n + 4)·eps·(mean |a| + mean |b| + |threshold|) of 0 is 0 (on the threshold)."""
    out = []
    n = len(rows)
    for j in range(d.shape[1]):
        total = 0.0
        size = 0.0
        for i in rows:
            total += float(d[i, j])
            size += float(mag[i, j])
        v = total / n - threshold
        tolerance = (n + 4.0) * np.finfo(float).eps * (size / n + abs(threshold))
        out.append(0.0 if abs(v) <= tolerance else v)
    return out


def crossing_of(a, b, steps, threshold, resamples, seed, level):
    """The crossing and its paired bootstrap: resample r uses ChaCha20 stream r of the seed and
    draws n row indices with below(n), the same rows of a and b."""
    d = np.array(a, dtype=float) - np.array(b, dtype=float)
    mag = np.abs(np.array(a, dtype=float)) + np.abs(np.array(b, dtype=float))
    n = d.shape[0]
    step, reason = first_crossing(mean_curve(d, mag, range(n), threshold), steps)
    found = []
    for rep in range(resamples):
        rng = Rng(seed, rep)
        rows = [rng.below(n) for _ in range(n)]
        x, _ = first_crossing(mean_curve(d, mag, rows, threshold), steps)
        if x is not None:
            found.append(x)
    tail = (1 - level) / 2
    # No interval for a curve that does not cross (the share that never cross says it).
    lo, hi = (None, None) if not found or step is None else (
        float(v) for v in np.quantile(found, [tail, 1 - tail]))
    return {"step": step, "reason": reason, "lo": lo, "hi": hi, "crossed": len(found),
            "never": (resamples - len(found)) / resamples}


def crossing_cases():
    # The hand-worked case of src/stats/crossing.rs: crosses at 233.33 between 200 and 300.
    print("crossing by hand:", crossing_of([[0, 1, 3], [0, 2, 5]], [[2, 2, 2], [4, 3, 2]],
                                          [100, 200, 300], 0.0, 1, 0, 0.95)["step"])
    gen = np.random.default_rng(1216)
    cases = []
    for c in range(60):
        n = int(gen.integers(1, 25))
        m = int(gen.integers(2, 7))
        steps = [float(x) for x in np.cumsum(gen.integers(1, 200, size=m))]
        kind = c % 5
        # The mean gap b − a shrinks along the steps and changes sign for most cases.
        start = {0: 1.0, 1: 1.0, 2: 0.3, 3: 5.0, 4: 1.0}[kind]
        slope = {0: 2.0 / m, 1: 0.5 / m, 2: 3.0, 3: 0.1, 4: 2.0 / m}[kind]
        noise = float(gen.choice([0.1, 0.5, 1.5]))
        b = gen.normal(size=(n, m)).round(4)
        a = (b - start + slope * np.arange(m) + noise * gen.normal(size=(n, m))).round(4)
        if kind == 4 and c % 2 == 0:
            a[:, 0] = b[:, 0]  # starts at the threshold
        threshold = 0.0 if kind in (0, 4) else round(float(gen.normal(scale=0.2)), 4)
        resamples = int(gen.integers(50, 250))
        seed = int(gen.integers(0, 2**32))
        level = float(gen.choice([0.95, 0.9, 0.8]))
        cases.append({"a": a.tolist(), "b": b.tolist(), "steps": steps, "threshold": threshold,
                      "bootstrap": resamples, "seed": seed, "level": level,
                      "want": crossing_of(a, b, steps, threshold, resamples, seed, level)})
    write_cases("crossing_cases", cases)


SECTIONS = {f.__name__: f for f in [quantiles, quantile_summary, wilson, mcnemar, welch, stouffer, auc, conformal,
                                     precision_cases, crossing_cases]}

if __name__ == "__main__":
    for name in sys.argv[1:] or SECTIONS:
        print(f"== {name}")
        SECTIONS[name]()
