#!/usr/bin/env python3
"""Writes the fixture's external artifacts (data/) from the numbers the paper prints.

The paper (demonstration-unlearning.tex) prints summaries, not raw data. This script turns each
printed summary into the smallest raw input consistent with it, so that dossier's audits
recompute the printed numbers from raw inputs instead of reading typed summaries:

- hardware trials (Table tab:trials): per-trial 0/1 outcomes and a failure-mode label, paired by
  initial position, with exactly the printed successes k/20, the printed McNemar (b, c) against
  the arm's ceiling, and the printed dominant failure mode with its count;
- PushT (Tables tab:pushtgate and tab:pushtseeds): per-seed rollout outcomes, 250 rollouts a
  seed, with k = rate x 250 successes (every printed rate is a multiple of 0.4 points, so k is
  an integer and exact);
- ACT action banks (Table tab:floors): small `.npy` banks [obs, samples, horizon, dim] whose
  divergences (SPEC 6.2) reproduce the printed per-region numbers under both horizon
  conventions, and whose retrain floor has the printed mean and SD over its 3 pairs.

What the paper does not print is chosen here and says so: the trial positions of the failures,
the labels of the non-dominant failures, the order of successes among a seed's rollouts, and
the bank geometry. None of it changes a printed statistic (the script checks each one).

Standard library only (numpy is not required): a `.npy` file is a short header plus raw
little-endian float64. Run from anywhere: `python3 tools/transcribe.py`; it writes next to
itself, into ../data, and is deterministic (rerunning reproduces the checked-in bytes).
"""

import json
import math
import os
import struct
from collections import Counter

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

# --- Hardware trials (Table tab:trials) -----------------------------------------------------
# Per condition: (successes k, McNemar b, McNemar c, dominant failure mode, its count).
# b = ceiling succeeded and the condition failed; c = the reverse.
TRIALS = {
    "act": {
        "ceiling": (20, None, None, None, 0),
        "redirect": (18, 2, 0, "dropped_short", 1),
        "ft": (9, 11, 0, "sway_and_knock", 8),
        "ascent": (7, 13, 0, "sway_and_knock", 10),
        "theta0": (5, 15, 0, "sway_and_knock", 14),
    },
    "pi05": {
        "ceiling": (19, None, None, "dropped_short", 1),
        "redirect": (17, 3, 1, "dropped_short", 3),
        "ft": (18, 2, 1, "dropped_short", 1),
        "ascent": (8, 12, 1, "sway_and_knock", 9),
        "theta0": (2, 17, 0, "sway_and_knock", 17),
    },
}
N_TRIALS = 20
# Not printed: the order in which initial positions fail (a condition with f failures off the
# ceiling's failures fails at the first f positions of this order, so harder positions fail
# first), and the ceiling's own failed position on pi0.5. Position 0 is the film-strip trial
# (Fig. fig:filmstrip): ceiling and redirect succeed there, theta0 topples the assembly.
POSITION_ORDER = [7, 12, 3, 18, 0, 9, 15, 1, 10, 4, 19, 6, 14, 2, 17, 8, 11, 5, 16, 13]
CEILING_FAILS = {"act": [], "pi05": [13]}
# Not printed: the labels of the failures that are not the dominant mode. The text names the
# other modes: "dropped-short, timeout" (Sec. sec:hw). Where two modes tie (ACT redirect, pi0.5
# FT: one each), the tally's rule (ties go to the first label in sorted order) picks the
# printed one; `timeout` sorts after `dropped_short`.
OTHER_MODES = ["dropped_short", "timeout"]

# --- PushT (Table tab:pushtgate; Table tab:pushtseeds for the s1000 edits) ------------------
ROLLOUTS = 250
PUSHT_CEILING = [75.6, 76.0, 70.4, 64.4, 76.8]  # success per seed (%), 5 retrains
PUSHT_THETA0 = {"s1000": 52.4, "s2000": 58.0, "s3000": 63.2}  # 3 theta0 seeds
# Delta success (points) of each s1000 edit against s1000's own theta0 (tab:pushtseeds).
PUSHT_S1000_DELTA = {"ascent020": -0.4, "ascent050": +8.0, "ft200": +1.2}

# --- ACT banks (Table tab:floors): per region, executed slice (25 steps) then full plan (50) --
REGIONS = ["PRE", "BRANCH", "POST", "TAIL"]  # the observations' order in every bank
FLOOR = {  # mean, SD over the 3 retrain pairs
    "exec": {"BRANCH": (1.81, 0.07), "POST": (2.01, 0.08), "PRE": (2.83, 0.14), "TAIL": (7.27, 0.97)},
    "full": {"BRANCH": (1.83, 0.06), "POST": (3.27, 0.03), "PRE": (3.44, 0.11), "TAIL": (8.93, 0.64)},
}
MODELS = {  # BRANCH, POST, PRE, TAIL: executed slice, then full plan
    "theta0": ([3.99, 13.25, 4.48, 16.51], [9.70, 16.86, 6.03, 22.73]),
    "r200": ([3.45, 7.21, 4.10, 15.90], [3.79, 9.02, 5.09, 22.12]),
    "r400": ([3.48, 6.27, 3.84, 16.37], [3.80, 8.06, 4.72, 22.76]),
    "b50": ([3.96, 14.09, 4.54, 20.58], [10.49, 20.14, 6.02, 25.82]),
    "b100": ([4.30, 14.28, 4.80, 21.72], [11.96, 20.46, 6.45, 26.93]),
    "b200": ([5.25, 15.84, 5.70, 23.44], [13.83, 22.21, 7.60, 28.60]),
    "b300": ([8.01, 19.26, 9.90, 29.12], [19.82, 26.84, 13.73, 33.49]),
    "b400": ([7.97, 18.68, 11.56, 30.15], [19.98, 26.28, 16.18, 34.43]),
    "ft200": ([3.92, 12.23, 4.31, 16.12], [9.58, 16.04, 5.72, 22.24]),
}
TABLE_REGIONS = ["BRANCH", "POST", "PRE", "TAIL"]  # the column order of MODELS
EXEC, FULL = 25, 50


def write(rel, text):
    path = os.path.join(DATA, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w", newline="\n") as f:
        f.write(text)


def trials():
    for arm, conds in TRIALS.items():
        ceiling_fails = CEILING_FAILS[arm]
        order = [p for p in POSITION_ORDER if p not in ceiling_fails]
        outcomes = {}
        for cond, (k, b, c, mode, count) in conds.items():
            if cond == "ceiling":
                failed = list(ceiling_fails)
            else:
                # b failures where the ceiling succeeded; c successes where it failed; the
                # rest of the ceiling's failed positions fail here too.
                failed = order[:b] + ceiling_fails[c:]
            assert len(failed) == N_TRIALS - k, (arm, cond)
            # The dominant mode on the last `count` failures; the other modes, in turn, on the
            # failures before them.
            others = [m for m in OTHER_MODES if m != mode]
            n_other = len(failed) - count
            modes = {
                pos: others[i % len(others)] if i < n_other else mode
                for i, pos in enumerate(failed)
            }
            rows = ["trial,success,mode"]
            for t in range(N_TRIALS):
                rows.append(f"{t},0,{modes[t]}" if t in modes else f"{t},1,")
            write(f"trials/{arm}-{cond}.csv", "\n".join(rows) + "\n")
            outcomes[cond] = ([0 if t in modes else 1 for t in range(N_TRIALS)], modes)
        # Check every printed number of the arm.
        ref = outcomes["ceiling"][0]
        for cond, (k, b, c, mode, count) in conds.items():
            x, modes = outcomes[cond]
            assert sum(x) == k
            if b is not None:
                assert sum(r == 1 and y == 0 for r, y in zip(ref, x)) == b, (arm, cond)
                assert sum(r == 0 and y == 1 for r, y in zip(ref, x)) == c, (arm, cond)
            tally = Counter(modes.values())
            if mode is None:
                assert not tally
            else:
                top = max(tally.values())
                assert min(l for l, n in tally.items() if n == top) == mode, (arm, cond, tally)
                assert tally[mode] == count
        if arm == "pi05":
            # The film-strip trial: ceiling and redirect seat the cup, theta0 topples it.
            assert outcomes["ceiling"][0][0] == outcomes["redirect"][0][0] == 1
            assert outcomes["theta0"][1][0] == "sway_and_knock"


def rollouts(rel, rate):
    k = rate * ROLLOUTS / 100
    assert abs(k - round(k)) < 1e-9, (rel, rate)
    k = round(k)
    # Successes spread evenly over the seed's rollouts (their order is not printed).
    rows = ["rollout,success"]
    for i in range(ROLLOUTS):
        hit = (i + 1) * k // ROLLOUTS > i * k // ROLLOUTS
        rows.append(f"{i},{int(hit)}")
    assert sum(int(r.split(",")[1]) for r in rows[1:]) == k
    write(rel, "\n".join(rows) + "\n")


def pusht():
    for i, rate in enumerate(PUSHT_CEILING, start=1):
        rollouts(f"pusht/ceiling-{i}.csv", rate)
    for seed, rate in PUSHT_THETA0.items():
        rollouts(f"pusht/theta0-{seed}.csv", rate)
    for edit, delta in PUSHT_S1000_DELTA.items():
        rollouts(f"pusht/s1000-{edit}.csv", round(PUSHT_THETA0["s1000"] + delta, 1))


def npy(rel, shape, values):
    """A version-1.0 `.npy` file of little-endian float64 in C order."""
    assert len(values) == math.prod(shape)
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (%s), }" % ", ".join(
        str(d) for d in shape
    )
    # Magic (6) + version (2) + length (2) + header, padded with spaces to a multiple of 64,
    # ending in a newline (the layout numpy writes).
    pad = 64 - (10 + len(header) + 1) % 64
    header = header + " " * (pad % 64) + "\n"
    body = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode("latin1")
    body += struct.pack("<%dd" % len(values), *values)
    path = os.path.join(DATA, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(body)


def banks():
    """Three retrains and nine models, one observation per region, one sample, 3 action dims.

    Within each region and each block of steps (the executed 25, then the 25 after them), every
    step holds the same points. The retrains sit at r1 = (0, 0, 0), r2 = (a, 0, 0),
    r3 = (p, q, 0), so that their pairwise L1 distances are any three lengths d12, d13, d23
    that obey the triangle inequality: a = d12, p = (d13 - d23 + d12) / 2,
    q = (d13 + d23 - d12) / 2. Over the executed block the pairs are the floor's mean - SD,
    mean, mean + SD (so mean and sample SD over pairs are the printed ones); over the late
    block each pair is 2 * full - executed, so its mean over all 50 steps is the full-plan
    value. A model sits at (0, 0, h): its distances to the retrains are h, d12 + h, d13 + h,
    whose average is the printed divergence when h = target - (d12 + d13) / 3.
    """
    dims = 3

    def pairs(region, convention):
        mean, sd = FLOOR[convention][region]
        return [mean - sd, mean, mean + sd]  # pairs (1,2), (1,3), (2,3)

    def late(exec_value, full_value):
        return 2 * full_value - exec_value

    geometry = {}  # region -> block -> (d12, d13, d23)
    for r in REGIONS:
        e, f = pairs(r, "exec"), pairs(r, "full")
        geometry[r] = {"exec": e, "late": [late(x, y) for x, y in zip(e, f)]}

    def retrain_point(i, d):
        d12, d13, d23 = d
        a, p, q = d12, (d13 - d23 + d12) / 2, (d13 + d23 - d12) / 2
        assert min(a, p, q) >= 0 and p <= a
        return [(0.0, 0.0, 0.0), (a, 0.0, 0.0), (p, q, 0.0)][i]

    def bank(point):  # point(region, block) -> (x, y, z)
        values = []
        for r in REGIONS:
            for t in range(FULL):
                values.extend(point(r, "exec" if t < EXEC else "late"))
        return values

    shape = (len(REGIONS), 1, FULL, dims)
    for i in range(3):
        npy(f"banks/retrain-{i + 1}.npy", shape, bank(lambda r, blk: retrain_point(i, geometry[r][blk])))
    for name, (exec_values, full_values) in MODELS.items():
        target = {}
        for r, e, f in zip(TABLE_REGIONS, exec_values, full_values):
            target[r] = {"exec": e, "late": late(e, f)}

        def point(r, blk):
            d12, d13, _ = geometry[r][blk]
            h = target[r][blk] - (d12 + d13) / 3
            assert h >= 0, (name, r, blk)
            return (0.0, 0.0, h)

        npy(f"banks/{name}.npy", shape, bank(point))
    write("banks/regions.json", json.dumps(REGIONS) + "\n")


if __name__ == "__main__":
    trials()
    pusht()
    banks()
