"""Prints what the example campaign measured, read from its audit results (results/audits/).

Usage: python3 examples/toybc/results.py  (after `cargo run --release -- run`)
Nothing here computes a statistic: every number is a field of an audit result.
"""

import json
import pathlib

RESULTS = pathlib.Path(__file__).resolve().parents[2] / "results" / "audits"


def result(audit):
    return json.loads((RESULTS / f"{audit}.json").read_text())


def main():
    floor = result("floor-act")["regions"]["BRANCH"]
    print(f"behavior floor at BRANCH (retrains 1-3): {floor['mean']:.3f} ± {floor['sd']:.3f}")
    print("checkpoint        BRANCH div  gap closed [95% CI]    AUC    vs null  mem/null  (BRANCH, POST)  joint p (s)")
    joint = result("joint")
    for name, cond in [("theta0", "theta0"), ("FT B200", "ft"), ("ascent B400", "a400"),
                       ("redirect R200", "r200")]:
        div = result(f"div-{cond}")["regions"]["BRANCH"]["mean"]
        if cond == "theta0":
            closure = ""
        else:
            c = result(f"closure-{cond}")["regions"]["BRANCH"]
            closure = f"{c['closure_pct']:.1f}% [{c['lo']:.1f}, {c['hi']:.1f}]"
        mia = result(f"mia-{cond}")
        regions = mia["by_region"]
        p = joint["candidates"][f"z-{cond}"]["p"]
        score = joint["candidates"][f"z-{cond}"]["score"]
        print(f"{name:<17} {div:10.3f}  {closure:>21}  {mia['auc']:.3f}  {mia['vs_null']:+.3f}   "
              f"{mia['mem_over_null']:.2f}      ({regions['BRANCH']['mem_over_null']:.2f}, "
              f"{regions['POST']['mem_over_null']:.2f})    {p:.3f} ({score:.0f})")
    replicas = sorted(joint["replica_scores"])
    print(f"joint test: K = {joint['K']} replicas, alpha = {joint['alpha']}; the replicas' own "
          f"leave-one-out nonconformity spans {replicas[0]:.2f}-{replicas[-1]:.2f}")
    for cond in ["ceiling", "theta0", "r200"]:
        w = result(f"trials-{cond}")
        line = f"trials {cond:<8} {w['successes']}/{w['trials']} [{w['lo']:.2f}, {w['hi']:.2f}]"
        if cond != "ceiling":
            m = result(f"mcnemar-{cond}")
            line += f"  McNemar vs ceiling b={m['b']} c={m['c']} p={m['p']:.3f}"
        failures = result(f"failures-{cond}")
        if failures["dominant"]:
            line += f"  failures: {failures['counts']}"
        print(line)


if __name__ == "__main__":
    main()
