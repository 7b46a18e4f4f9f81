#!/usr/bin/env python3
"""Slow checks of the punch pull-off (ctest label `slow`, excluded from the default suite).

Usage: punch_series.py MCAFRAC SOURCE_DIR WORK_DIR CHECK
  CHECK = size_effect | loading_rate

size_effect  (issue 3): the paper's tension pull-off (examples/punch_tension.toml, e = 1, von Mises
             Y = 200 MPa) at d = 2 mm and 1 mm. With a constant threshold the strength must fall as
             d falls (paper Eq. 6). With Y(d) = Y0 (d0/d)^0.4 (d0 = 1 mm) the two strengths must be
             closer than without, for the pair tensor with which the corner controls detachment
             ("face"); for the default "mean" tensor the result is printed (the punch section,
             not the corner, limits the peak there; docs/model.md §11).
loading_rate (issue 3): d = 2 mm at the default speed and at half of it: strengths within 1 %,
             and before the first break top and bottom reactions within 1 % and kinetic energy
             below 1 % of the elastic energy.
"""
import json
import os
import subprocess
import sys


def run(mcafrac, config, out, sets):
    cmd = [mcafrac, "run", config, "-q", "-o", out]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)


def main():
    mcafrac, src, work, check = sys.argv[1:5]
    config = os.path.join(src, "examples", "punch_tension.toml")
    common = ["output.snapshots=0", "output.pairs=false"]
    failures = []
    if check == "size_effect":
        for tensor in ("mean", "face"):
            s = {}
            for lam in (0.0, 0.4):
                for d in (2e-3, 1e-3):
                    out = os.path.join(work, "size_%s_l%g_d%g" % (tensor, lam, d))
                    j = run(mcafrac, config, out, common + [
                        "geometry.element_size=%g" % d, "fracture.pair_tensor=\"%s\"" % tensor,
                        "fracture.size_exponent=%g" % lam, "fracture.reference_size=1e-3"])
                    s[(lam, d)] = j["strength_Pa"]
                    print("pair_tensor=%s lambda=%g d=%g mm: strength %.4g MPa, initiation %.4g MPa,"
                          " %d broken pairs, %s, %.0f s" % (
                              tensor, lam, d * 1e3, j["strength_Pa"] / 1e6,
                              j.get("initiation_stress_Pa", float("nan")) / 1e6,
                              j["broken_pairs"], j["stop_reason"], j["wall_seconds"]))
            falls = s[(0.0, 1e-3)] < s[(0.0, 2e-3)]
            gap0 = abs(s[(0.0, 2e-3)] - s[(0.0, 1e-3)])
            gap4 = abs(s[(0.4, 2e-3)] - s[(0.4, 1e-3)])
            print("pair_tensor=%s: strength falls with d: %s; |gap| %.4g MPa (lambda=0) vs %.4g MPa"
                  " (lambda=0.4)" % (tensor, falls, gap0 / 1e6, gap4 / 1e6))
            if not falls:
                failures.append("%s: strength does not fall as d falls" % tensor)
            if tensor == "face" and not gap4 < gap0:
                failures.append("face: lambda = 0.4 does not bring the strengths closer")
    elif check == "loading_rate":
        base = common + ["geometry.element_size=2e-3"]
        fast = run(mcafrac, config, os.path.join(work, "rate_v1"), base)
        v = fast["loading_velocity_m_per_s"]
        slow = run(mcafrac, config, os.path.join(work, "rate_v05"),
                   base + ["loading.velocity=%.17g" % (0.5 * v)])
        change = abs(slow["strength_Pa"] / fast["strength_Pa"] - 1)
        print("v0 = %.4g m/s: strength %.6g MPa; v0/2: %.6g MPa; change %.3g %%" % (
            v, fast["strength_Pa"] / 1e6, slow["strength_Pa"] / 1e6, 100 * change))
        for name, j in (("v0", fast), ("v0/2", slow)):
            print("%s: before the first break, max top/bottom mismatch %.3g %%, max kinetic/elastic"
                  " %.3g %%" % (name, 100 * j["max_reaction_mismatch_before_break"],
                               100 * j["max_kinetic_to_elastic_before_break"]))
            if j["max_reaction_mismatch_before_break"] >= 0.01:
                failures.append("%s: top and bottom reactions differ by >= 1 %%" % name)
            if j["max_kinetic_to_elastic_before_break"] >= 0.01:
                failures.append("%s: kinetic energy >= 1 %% of elastic" % name)
        if change >= 0.01:
            failures.append("halving the loading speed changes the strength by >= 1 %")
    else:
        print("unknown check", check)
        return 2
    for f in failures:
        print("FAIL:", f)
    print("%s: %d passed, %d failed" % (check, 0 if failures else 1, 1 if failures else 0))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
