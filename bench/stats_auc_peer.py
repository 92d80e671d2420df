#!/usr/bin/env python3
"""The peer of `dossier stats auc ... --bootstrap R --seed S --level 0.95` for
bench/stats-auc.sh: the same stratified percentile bootstrap of the rank AUC, written as a
reviewer would with numpy and scikit-learn (members and non-members resampled separately with
replacement, roc_auc_score per resample, numpy.percentile). Its draws come from numpy's
generator, so its interval agrees with dossier's statistically, not bit for bit.

    python3 bench/stats_auc_peer.py MEMBERS.txt NONMEMBERS.txt RESAMPLES SEED"""
import json
import sys

import numpy as np
from sklearn.metrics import roc_auc_score

members = np.loadtxt(sys.argv[1])
nonmembers = np.loadtxt(sys.argv[2])
resamples, seed = int(sys.argv[3]), int(sys.argv[4])
rng = np.random.default_rng(seed)
y = np.r_[np.ones(len(members)), np.zeros(len(nonmembers))]
aucs = np.empty(resamples)
for r in range(resamples):
    m = members[rng.integers(0, len(members), len(members))]
    n = nonmembers[rng.integers(0, len(nonmembers), len(nonmembers))]
    aucs[r] = roc_auc_score(y, np.r_[m, n])
lo, hi = np.percentile(aucs, [2.5, 97.5])
print(json.dumps({"auc": roc_auc_score(y, np.r_[members, nonmembers]), "lo": lo, "hi": hi}))
