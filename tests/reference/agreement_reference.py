#!/usr/bin/env python3
"""Independent reference values for the `agreement` and `spearman` statistics
(src/stats/agreement.rs, src/stats/correlation.rs), written to agreement_cases.json beside this
script, which `cargo test` reads (src/stats/agreement.rs and src/stats/correlation.rs tests).

    pip install numpy scipy statsmodels scikit-learn
    python3 tests/reference/agreement_reference.py    # rewrites agreement_cases.json

Inputs are drawn with a fixed numpy seed, so the file is reproducible.

agreement: agree, n, rate by counting; lo, hi by statsmodels
`proportion_confint(agree, n, 1 - level, method="wilson")`; kappa by scikit-learn
`cohen_kappa_score` and by statsmodels `cohens_kappa` (both stored); kappa_se by statsmodels
`cohens_kappa(table).std_kappa` (the Fleiss-Cohen-Everitt asymptotic SE under the
alternative). Labels are compared as text (the integer 1 and the string "1" are one label).

spearman: rho and the t-approximation p by `scipy.stats.spearmanr`. Exact permutation p (n! at
most the permutations asked for) by `scipy.stats.permutation_test((x,), lambda x:
spearmanr(x, y).statistic, permutation_type="pairings", n_resamples=N)`, which enumerates
every permutation. Random permutation p: dossier's draw order replayed with the pure-Python
ChaCha20 of rng_reference.py (permutation r is `Rng(seed, r).sample_indices(n, n)`, and y is
read through it: y'[i] = y[perm[i]]), each statistic by `spearmanr`, and the p-value by the
formula of scipy's `permutation_test` (scipy/stats/_resampling.py, scipy 1.17): with
gamma = |100·eps·observed|, p = min(1, 2·min(#{null <= obs + gamma} + 1,
#{null >= obs - gamma} + 1) / (N + 1))."""
import json
import math
import os
import sys
import warnings

import numpy as np
from scipy import stats
from sklearn.metrics import cohen_kappa_score, confusion_matrix
from statsmodels.stats.inter_rater import cohens_kappa
from statsmodels.stats.proportion import proportion_confint

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rng_reference import Rng  # noqa: E402

SEED = 20261216
WORDS = ["slip", "grasp", "drop", "miss", "ok", "über", "a b"]


def agreement_case(a, b, level):
    ta, tb = [str(x) for x in a], [str(x) for x in b]
    cats = sorted(set(ta) | set(tb))
    agree = sum(1 for x, y in zip(ta, tb) if x == y)
    n = len(ta)
    lo, hi = proportion_confint(agree, n, round(1 - level, 12), method="wilson")
    table = confusion_matrix(ta, tb, labels=cats)
    with np.errstate(all="ignore"):
        sk = float(cohen_kappa_score(ta, tb, labels=cats))
        res = cohens_kappa(table)
    kappa_sm = None if math.isnan(res.kappa) else float(res.kappa)
    se = None if math.isnan(res.std_kappa) else float(res.std_kappa)
    # std_kappa is nan where the variance is a negative rounding residue of 0; the variance
    # itself is kept to compare with.
    var = None if math.isnan(res.var_kappa) else float(res.var_kappa)
    return {
        "a": a, "b": b, "level": level,
        "agree": agree, "n": n, "rate": agree / n, "lo": float(lo), "hi": float(hi),
        "kappa_sklearn": None if math.isnan(sk) else sk, "kappa_statsmodels": kappa_sm,
        "kappa_se": se, "kappa_var": var, "categories": len(cats),
    }


def agreement_cases(rng):
    cases = []
    # The paper: live keys agreed with the blind labels on 199 of 200 episodes.
    a = [int(x) for x in rng.integers(0, 3, 200)]
    b = list(a)
    b[17] = (b[17] + 1) % 3
    cases.append(agreement_case(a, b, 0.95))
    # All one label on both sides: expected agreement 1, kappa undefined.
    cases.append(agreement_case(["ok"] * 5, ["ok"] * 5, 0.95))
    cases.append(agreement_case([1], [1], 0.9))
    # Two raters who never use the same label: expected agreement 0.
    cases.append(agreement_case(["x"] * 4, ["y"] * 4, 0.95))
    # The integer 1 and the string "1" are one label.
    cases.append(agreement_case([1, 2, "1", 3], ["1", 2, 1, "3"], 0.95))
    for i in range(60):
        n = int(rng.choice([1, 2, 3, 5, 8, 13, 30, 80, 200]))
        k = int(rng.integers(1, 6))
        flip = float(rng.choice([0.0, 0.1, 0.4, 1.0]))
        a = rng.integers(0, k, n)
        b = np.where(rng.random(n) < flip, rng.integers(0, k + int(rng.integers(0, 2)), n), a)
        if i % 3 == 0:
            a = [WORDS[x] for x in a]
            b = [WORDS[x] for x in b]
        else:
            a = [int(x) for x in a]
            b = [int(x) for x in b]
        level = float(rng.choice([0.95, 0.9, 0.99]))
        cases.append(agreement_case(a, b, level))
    return cases


def spearman_t_cases(rng):
    cases = []
    for i in range(60):
        n = int(rng.choice([3, 4, 5, 7, 10, 20, 50, 120]))
        x = rng.normal(size=n)
        y = float(rng.choice([0.0, 0.5, 0.9, -0.7])) * x + rng.normal(size=n)
        if i % 3 == 1:  # ties
            x = np.round(x * 2)
        if i % 4 == 2:
            y = np.round(y)
        x = [float(v) for v in x]
        y = [float(v) for v in y]
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            continue
        res = stats.spearmanr(x, y)
        cases.append({"x": x, "y": y, "rho": float(res.statistic), "p": float(res.pvalue)})
    return cases


def scipy_p(observed, null, exact):
    """The p-value of scipy's permutation_test, alternative="two-sided" (its formula)."""
    null = np.asarray(null, float)
    adjustment = 0 if exact else 1
    gamma = abs(np.finfo(float).eps * 100 * observed)
    less = (np.count_nonzero(null <= observed + gamma) + adjustment) / (len(null) + adjustment)
    greater = (np.count_nonzero(null >= observed - gamma) + adjustment) / (len(null) + adjustment)
    return float(np.clip(min(less, greater) * 2, 0, 1))


def rho(x, y):
    return stats.spearmanr(x, y).statistic


def spearman_exact_cases(rng):
    cases = []
    for i in range(16):
        n = int(rng.integers(2, 8))
        x = [float(v) for v in np.round(rng.normal(size=n), 1 if i % 2 else 3)]
        y = [float(v) for v in np.round(0.8 * np.array(x) + rng.normal(size=n), 1 if i % 3 else 3)]
        if np.ptp(x) == 0 or np.ptp(y) == 0:
            continue
        perms = math.factorial(n) + int(rng.integers(0, 50))
        res = stats.permutation_test((x,), lambda xs: rho(xs, y), permutation_type="pairings",
                                     n_resamples=perms, alternative="two-sided")
        assert len(res.null_distribution) == math.factorial(n)
        cases.append({"x": x, "y": y, "permutations": perms, "rho": float(res.statistic),
                      "p": float(res.pvalue), "used": math.factorial(n)})
    return cases


def spearman_random_cases(rng):
    cases = []
    for i in range(12):
        n = int(rng.choice([8, 9, 12, 20]))
        x = [float(v) for v in np.round(rng.normal(size=n), 1)]
        y = [float(v) for v in np.round(float(rng.choice([0.0, 0.6])) * np.array(x)
                                        + rng.normal(size=n), 1)]
        perms = int(rng.choice([49, 99, 300]))
        seed = int(rng.integers(0, 2**63))
        observed = rho(x, y)
        null = []
        for r_ in range(perms):
            perm = Rng(seed, r_).sample_indices(n, n)
            null.append(rho(x, [y[j] for j in perm]))
        cases.append({"x": x, "y": y, "permutations": perms, "seed": seed,
                      "rho": float(observed), "p": scipy_p(observed, null, False)})
    return cases


def main():
    warnings.simplefilter("ignore")  # sklearn and scipy warn about one label or constant input
    rng = np.random.default_rng(SEED)
    out = {
        "about": "written by tests/reference/agreement_reference.py; do not edit",
        "agreement": agreement_cases(rng),
        "spearman_t": spearman_t_cases(rng),
        "spearman_exact": spearman_exact_cases(rng),
        "spearman_random": spearman_random_cases(rng),
    }
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "agreement_cases.json")
    # One case per line, so that a regenerated file diffs case by case.
    with open(path, "w") as f:
        f.write("{\n")
        items = list(out.items())
        for i, (k, v) in enumerate(items):
            f.write(f" {json.dumps(k)}: ")
            if isinstance(v, list):
                f.write("[\n" + ",\n".join("  " + json.dumps(c, ensure_ascii=False) for c in v) + "\n ]")
            else:
                f.write(json.dumps(v, ensure_ascii=False))
            f.write(",\n" if i < len(items) - 1 else "\n")
        f.write("}\n")
    for k, v in out.items():
        if isinstance(v, list):
            print(k, len(v))
    paper = out["agreement"][0]
    print("paper 199/200:", {k: paper[k] for k in ["agree", "n", "rate", "lo", "hi"]})


if __name__ == "__main__":
    main()
