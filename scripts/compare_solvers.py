#!/usr/bin/env python3
"""Cross-validation table of the explicit and quasi-static solvers (docs/quasi_static.md §6).

Usage: compare_solvers.py DIR [PREFIX]   where DIR holds run directories named
exp_{tension,shear}_e{E}_d{D} (explicit) and PREFIX_{tension,shear}_e{E}_d{D} (quasi-static,
PREFIX default "qs"), each with load.csv and summary.json.
Elastic stiffness: explicit = least-squares slope of force vs displacement over the rows before
the first break that lie after twice the ramp time and above 20 % of the first-break force
(F = kU + c; the offset takes the lag of the wave front); quasi-static = the unit solve's force.
"""
import csv, json, os, sys


def explicit_slope(run):
    rows = list(csv.DictReader(open(os.path.join(run, "load.csv"))))
    s = json.load(open(os.path.join(run, "summary.json")))
    t0 = 2 * s["ramp_time_s"]
    pre = [r for r in rows if float(r["broken_pairs"]) == 0 and float(r["time_s"]) > t0]
    if len(pre) < 3:
        return float("nan")
    fmax = max(float(r["force_N_per_m"]) for r in pre)
    pts = [(float(r["displacement_m"]), float(r["force_N_per_m"])) for r in pre
           if float(r["force_N_per_m"]) > 0.2 * fmax]
    n = len(pts)
    su = sum(u for u, _ in pts); sf = sum(f for _, f in pts)
    suu = sum(u * u for u, _ in pts); suf = sum(u * f for u, f in pts)
    return (n * suf - su * sf) / (n * suu - su * su)


def main(d, qs_prefix="qs"):
    print("| mode | e | d (mm) | stiffness explicit (N/m²) | quasi-static | diff | strength explicit (MPa) | quasi-static | diff | breaks expl./q-s | stop expl./q-s | wall expl./q-s (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for dd in ["2e-3", "1e-3", "5e-4"]:
        for mode in ["tension", "shear"]:
            for e in ["0.2", "1", "10"]:
                xe = os.path.join(d, f"exp_{mode}_e{e}_d{dd}")
                xq = os.path.join(d, f"{qs_prefix}_{mode}_e{e}_d{dd}")
                if not (os.path.exists(xe + "/summary.json") and os.path.exists(xq + "/summary.json")):
                    continue
                se = json.load(open(xe + "/summary.json")); sq = json.load(open(xq + "/summary.json"))
                ke = explicit_slope(xe); kq = sq["initial_stiffness_N_per_m2"]
                fe = se["strength_Pa"] / 1e6; fq = sq["strength_Pa"] / 1e6
                print(f"| {mode} | {e} | {float(dd)*1e3:g} | {ke:.5g} | {kq:.5g} | {100*(kq/ke-1):+.2f} % | "
                      f"{fe:.2f} | {fq:.2f} | {100*(fq/fe-1):+.2f} % | {se['broken_pairs']}/{sq['broken_pairs']} | "
                      f"{se['stop_reason']}/{sq['stop_reason']} | {se['wall_seconds']:.0f}/{sq['wall_seconds']:.1f} |")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".", sys.argv[2] if len(sys.argv) > 2 else "qs")
