#!/usr/bin/env python3
"""Independent reference values for src/stats/ (the audit statistics) and tests/it/stats.rs.

Every constant those tests pin was printed by this script: scipy, statsmodels, numpy and
scikit-learn compute the statistics; the seeded ones (bootstrap, permutation) replay dossier's
documented draw order with the pure-Python ChaCha20 of rng_reference.py, so a bootstrap interval
is recomputed here with sklearn's roc_auc_score on each resample and numpy's percentile.

    pip install numpy scipy statsmodels scikit-learn
    python3 tests/reference/stats_reference.py          # all sections
    python3 tests/reference/stats_reference.py welch    # one section

The tests never run this script; they hold its output as constants."""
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


SECTIONS = {f.__name__: f for f in [quantiles, quantile_summary, wilson, mcnemar, welch, stouffer, auc, conformal]}

if __name__ == "__main__":
    for name in sys.argv[1:] or SECTIONS:
        print(f"== {name}")
        SECTIONS[name]()
