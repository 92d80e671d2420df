#!/usr/bin/env python3
"""Writes the inputs of the fixture's grid tables (data/printed/, data/pi05/, data/pusht/s2000-*,
data/pusht/s3000-*) from the numbers the paper (demonstration-unlearning.tex) prints.

A second transcription, frozen after the first (tools/transcribe.py, whose freeze it must not
touch): the tables it feeds are the method comparisons (tab:fourteen, tab:fairness), the
per-seed tables (tab:pushtseeds, tab:lrcliff), the region table (tab:regions) and the pi0.5
robot results (tab:pi05robot).

Where the paper prints the raw inputs of a number, the raw inputs are written and dossier
computes the number: the PushT success deltas of tab:pushtseeds are differences of success
rates over 250 rollouts (the s2000 and s3000 edits' rollouts are written here, k = rate x 250,
with rate = the seed's own theta0 rate plus the printed delta; every such rate is a multiple
of 0.4 points, so k is exact). Where it prints only a summary (a method's recovery, a loss
change, a region's mem/null), the summary is the input, written as printed, one JSON file per
table row, and dossier's audits read it; nothing in a table is typed into a manifest.

The pi0.5 channels (tab:pi05robot) print mean +- SD over 20 trials; the trials are not printed,
so each condition gets the smallest input consistent with them: 10 trials at mean - a and 10
at mean + a, a = SD * sqrt(19/20), whose mean and sample SD are the printed ones (carry time:
only a mean is printed, so all 20 trials carry it). Which trial is high or low is not printed
and changes no statistic.

Standard library only. Run from anywhere: `python3 tools/transcribe_grid.py`; deterministic.
"""

import json
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")


def write(rel, text):
    path = os.path.join(DATA, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", newline="\n") as f:
        f.write(text)


def row(rel, values):
    write(rel, json.dumps(values, sort_keys=True) + "\n")


# --- tab:fourteen: recovery (% of the theta0 -> retrain success gap) and AUC-dist -------------
# A list is the values the paper prints for the row's seeds or methods (redirect: its seed
# range "+12 to +33"; the earlier batch: "-46 to -130" and "0.025--0.8" over GA, SCRUB and
# relabel); fine-tune's note prints its seed range too ("-36 to +49").
FOURTEEN = {
    "redirect": {"recovery": [12, 33], "auc_dist": 0.210},
    "finetune": {"recovery": -3.5, "seed_recovery": [-36, 49], "auc_dist": 0.249},
    "euk": {"recovery": -101, "auc_dist": 0.008},
    "blindspot": {"recovery": -97, "auc_dist": 0.097},
    "rmu": {"recovery": -101, "auc_dist": 0.109},
    "neggradplus": {"recovery": -101, "auc_dist": 0.109},
    "fisher": {"recovery": -101, "auc_dist": 0.165},
    "simnpo": {"recovery": -85, "auc_dist": 0.156},
    "npo": {"recovery": -68, "auc_dist": 0.135},
    "ssd": {"recovery": -98, "auc_dist": 0.157},
    "taskvector": {"recovery": -94, "auc_dist": 0.391},
    "earlier": {"recovery": [-46, -130], "auc_dist": [0.025, 0.8]},
}

# --- tab:fairness: the best-tuned baselines (mean SR over 2 seeds, recovery, AUC-dist) --------
FAIRNESS = {
    "npo-tether10": {"mean_sr": 0.168, "recovery": -31, "auc_dist": 0.119},
    "npo-tether3": {"mean_sr": 0.128, "recovery": -41, "auc_dist": 0.108},
    "simnpo": {"mean_sr": 0.118, "recovery": -53, "auc_dist": 0.070},
    "neggrad-tether10": {"mean_sr": 0.068, "recovery": -63, "auc_dist": 0.024},
    "ssd": {"mean_sr": 0.070, "recovery": -63, "auc_dist": 0.218},
    "ga-tether10": {"mean_sr": 0.047, "recovery": -70, "auc_dist": 0.040},
    "blindspot": {"mean_sr": 0.035, "recovery": -77, "auc_dist": 0.098},
}

# --- tab:pushtseeds: per seed and operator, delta success (points, vs the seed's own theta0),
# the loss changes from the edit reports (%), and the steps taken of the budget ---------------
PUSHT_THETA0 = {"s1000": 52.4, "s2000": 58.0, "s3000": 63.2}  # as tools/transcribe.py
ROLLOUTS = 250
SEEDS = {
    "s1000": {"ascent020": (-0.4, 6.1, 43.1, 200), "ascent050": (+8.0, 42.7, 180.9, 150), "ft200": (+1.2, 2.2, 2.8, 200)},
    "s2000": {"ascent020": (+3.6, 11.3, 40.4, 200), "ascent050": (+11.6, 33.8, 141.0, 150), "ft200": (-1.2, 3.6, 3.7, 200)},
    "s3000": {"ascent020": (+1.6, 19.1, 77.5, 200), "ascent050": (+2.4, 68.7, 249.6, 150), "ft200": (-6.4, 5.0, 1.5, 200)},
}
BUDGET = 200

# --- tab:lrcliff: the FT control against the learning rate, and the voided ascent grid -------
# (steps taken, retain %, forget %, collateral %), budget 200 steps.
LRCLIFF = {
    "ft-lr1e-6": (200, 0.07, 1.62, 1.59),
    "ft-lr2.5e-6": (200, 2.15, 2.77, 1.86),
    "ft-lr1e-5": (200, 12.29, 9.51, 3.50),
    "void-r020": (100, 40.3, 325.3, 126.3),
    "void-r032": (100, 72.9, 403.9, 158.1),
    "void-r050": (100, 110.4, 356.0, 145.1),
}

# --- tab:regions: region-resolved mem/null, and each region's share of the frames (%) ---------
REGIONS = {
    "PRE": (46.6, {"theta0": 0.33, "ft200": 0.32, "r200": 0.52, "b300": 2.31}),
    "BRANCH": (8.6, {"theta0": 0.26, "ft200": 0.21, "r200": 1.07, "b300": 2.19}),
    "POST": (7.8, {"theta0": 0.20, "ft200": 0.17, "r200": 0.68, "b300": 1.27}),
    "TAIL": (37.0, {"theta0": 0.17, "ft200": 0.13, "r200": 0.20, "b300": 1.30}),
}

# --- tab:pi05robot: release and grasp angle (mean, SD over 20 trials, degrees), carry time (s)
PI05 = {
    "ceiling": ((15.1, 1.6), (-20.6, 0.8), 2.95),
    "redirect": ((14.3, 1.5), (-16.6, 5.8), 2.43),
    "ft": ((13.8, 2.3), (-15.0, 8.8), 2.87),
    "ascent": ((13.3, 1.8), (-15.5, 7.0), 2.33),
    "theta0": ((11.3, 1.5), (-17.2, 5.9), 1.92),
}
N_TRIALS = 20


def rollouts(rel, rate):
    """As tools/transcribe.py: k = rate x 250 successes, spread evenly over the rollouts."""
    k = rate * ROLLOUTS / 100
    assert abs(k - round(k)) < 1e-9, (rel, rate)
    k = round(k)
    rows = ["rollout,success"]
    for i in range(ROLLOUTS):
        hit = (i + 1) * k // ROLLOUTS > i * k // ROLLOUTS
        rows.append(f"{i},{int(hit)}")
    assert sum(int(r.split(",")[1]) for r in rows[1:]) == k
    write(rel, "\n".join(rows) + "\n")


def two_point(mean, sd):
    """20 values, 10 at mean - a and 10 at mean + a, with sample SD `sd`."""
    a = sd * math.sqrt((N_TRIALS - 1) / N_TRIALS)
    values = [mean - a if i % 2 == 0 else mean + a for i in range(N_TRIALS)]
    m = sum(values) / N_TRIALS
    s = math.sqrt(sum((v - m) ** 2 for v in values) / (N_TRIALS - 1))
    assert abs(m - mean) < 1e-9 and abs(s - sd) < 1e-9, (mean, sd, m, s)
    return values


def main():
    for method, values in FOURTEEN.items():
        row(f"printed/fourteen/{method}.json", values)
    for method, values in FAIRNESS.items():
        row(f"printed/fairness/{method}.json", values)
    for seed, ops in SEEDS.items():
        for op, (delta, retain, forget, steps) in ops.items():
            row(f"printed/pushtseeds/{seed}-{op}.json",
                {"retain": retain, "forget": forget, "steps": steps, "budget": BUDGET})
            if seed != "s1000":  # the s1000 edits' rollouts are tools/transcribe.py's
                rollouts(f"pusht/{seed}-{op}.csv", round(PUSHT_THETA0[seed] + delta, 1))
    for name, (steps, retain, forget, collateral) in LRCLIFF.items():
        row(f"printed/lrcliff/{name}.json",
            {"steps": steps, "budget": BUDGET, "retain": retain, "forget": forget,
             "collateral": collateral})
    for region, (share, models) in REGIONS.items():
        row(f"printed/regions/{region.lower()}.json", dict(share=share, **models))
    for cond, (release, grasp, carry) in PI05.items():
        rel, gr = two_point(*release), two_point(*grasp)
        lines = ["trial,release,grasp,carry"]
        for t in range(N_TRIALS):
            lines.append(f"{t},{rel[t]!r},{gr[t]!r},{carry!r}")
        write(f"pi05/{cond}.csv", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
