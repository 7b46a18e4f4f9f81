#!/usr/bin/python3
"""Figures of an mcafrac size study (issue 4; Dimaki et al. 2018, Figs. 1-6).

Usage: /usr/bin/python3 scripts/study_report.py DIR [--paper-table] [--a A] [--x-max-fraction F]

Reads the CSV files that `mcafrac study` writes into DIR and writes, into DIR,

  fig1_sample.png            sample layout (Fig. 1) with a zoom on the hex packing at the punch
                             corner for the smallest element size
  fig2_tension_strength.png  tensile strength vs d, log-log, power-law fits (Eq. 6, Table 1)
  fig3_shear_strength.png    shear strength vs d (Eq. 7, Table 1)
  fig4_profiles.png          von Mises stress of the half-space surface vs x, one curve per d
  fig5_profile_fit.png       normalised profile p(x)/p(0) at the smallest d with the Eq. 9 fit
  fig6a_loading.png          loading diagrams of the mesh-dependent (Eq. 12) rerun
  fig6b_deviation.png        deviation of the rerun strengths from their mean, in %

and DIR/figures.md, a markdown list of the figures (relative links and captions; figures that
could not be drawn are listed with the reason) for the study report.

Inputs (all in DIR; columns are found by name, extra columns are ignored):
  strength.csv    mode,e,d,strength_Pa,broken_pairs,wall_s,threshold_factor,size_exponent
  profiles.csv    e,d,x_m,von_mises_Pa,nominal_stress_Pa
  runs.csv        name,mode,e,d,size_exponent,status  (+ runs/<name>/load.csv)
  invariance.csv  mode,e,d,strength_Pa,deviation      (deviation as a fraction, not %)
  table1.csv      e,mode,exponent,exponent_stderr,points  (optional: cross-check of the fits)
  study.json      optional: half_space_width, half_space_height, punch_width, punch_height,
                  element_sizes (m), top level or under "geometry"
Units: SI in the files (m, Pa); the figures show mm, MPa and um.

The fits are redone here with the same least squares as src/study/fit.cpp (log-log, standard
errors from the residual variance with n - 2 degrees of freedom), because table1.csv carries no
prefactor; a disagreement with table1.csv is reported. The Eq. 9 window is |x| < F*a (F = 0.95
by default, as fit_punch_profile); a is --a, else punch_width/2 from study.json, else 0.01 m.

--paper-table adds the paper's values for comparison: Table 1 slopes as dotted reference lines
in Figs. 2 and 3, the paper's lambda = 0.39 and Rao's 0.226 (e = 1) in Fig. 5, and the paper's
Table 1 in figures.md.

Each figure is drawn independently: missing or malformed input for one figure prints
"<figure>: skipped: <reason>" on stderr (and removes a stale PNG of that name) and the others are
still drawn. Input files are only read, never written; PNGs are written to a temporary file and
renamed, so a failure never leaves a half-written figure. Exit status: 0 when at least one figure
was written, 1 when none was (or DIR is not a directory), 2 for bad arguments.
"""

import argparse
import csv
import json
import math
import os
import sys
import tempfile

# Paper values (Dimaki et al. 2018): Table 1 (s tension, q shear per e), Fig. 5, Rao's Eq. 11.
PAPER_TABLE1 = {0.2: (0.30, 0.31), 1.0: (0.40, 0.41), 10.0: (0.44, 0.47)}
PAPER_LAMBDA = 0.39
RAO_LAMBDA_E1 = 0.226
DEFAULT_GEOMETRY = {  # m, the paper's sample (Sec. 2)
    "half_space_width": 0.1,
    "half_space_height": 0.125,
    "punch_width": 0.02,
    "punch_height": 0.03,
}
STRENGTH_COLUMNS = ["mode", "e", "d", "strength_Pa", "size_exponent"]
PROFILE_COLUMNS = ["e", "d", "x_m", "von_mises_Pa", "nominal_stress_Pa"]
RUNS_COLUMNS = ["name", "mode", "e", "d", "size_exponent", "status"]
DONE_STATUSES = {"done", "ok", "complete", "completed", "finished", "success"}
FIGURES = [
    "fig1_sample.png",
    "fig2_tension_strength.png",
    "fig3_shear_strength.png",
    "fig4_profiles.png",
    "fig5_profile_fit.png",
    "fig6a_loading.png",
    "fig6b_deviation.png",
]


class Skip(Exception):
    """A figure cannot be drawn; the message is the reason shown to the user."""


# ------------------------------------------------------------------------------------------
# Input
# ------------------------------------------------------------------------------------------


def read_table(path, required):
    """Rows of a CSV file as dicts (header names stripped); Skip when absent or incomplete."""
    name = os.path.relpath(path, OPTS.dir)
    if not os.path.isfile(path):
        raise Skip(f"{name} not found")
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise Skip(f"{name} is empty") from None
        missing = [c for c in required if c not in header]
        if missing:
            raise Skip(f"{name}: missing column(s) {', '.join(missing)}")
        rows = []
        for lineno, values in enumerate(reader, start=2):
            if not values or all(not v.strip() for v in values):
                continue
            if len(values) != len(header):
                raise Skip(f"{name} line {lineno}: {len(values)} fields, header has {len(header)}")
            row = {h: v.strip() for h, v in zip(header, values)}
            row["_line"] = lineno
            rows.append(row)
    if not rows:
        raise Skip(f"{name} has no data rows")
    return rows


def num(row, col, name):
    """A finite float from a CSV row, or Skip naming file, line and column."""
    try:
        v = float(row[col])
    except ValueError:
        raise Skip(
            f"{name} line {row['_line']}: column {col} is not a number: {row[col]!r}"
        ) from None
    if not math.isfinite(v):
        raise Skip(f"{name} line {row['_line']}: column {col} is not finite: {row[col]!r}")
    return v


def ekey(e):
    """Stiffness ratio rounded for grouping (1, 1.0 and 1.000000 are one series)."""
    return float(f"{e:.10g}")


def is_rerun(size_exponent):
    return abs(size_exponent) > 1e-12


def study_json():
    path = os.path.join(OPTS.dir, "study.json")
    if not os.path.isfile(path):
        return {}
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    if not isinstance(data, dict):
        raise Skip("study.json is not a JSON object")
    return data


def json_value(data, key):
    if key in data:
        return data[key]
    geo = data.get("geometry")
    if isinstance(geo, dict) and key in geo:
        return geo[key]
    return None


def punch_half_width():
    """a (m): --a, else punch_width/2 from study.json, else the paper's 0.01 m."""
    if OPTS.a is not None:
        return OPTS.a
    try:
        w = json_value(study_json(), "punch_width")
    except (Skip, ValueError, OSError):
        w = None
    if isinstance(w, (int, float)) and w > 0:
        return 0.5 * float(w)
    return 0.5 * DEFAULT_GEOMETRY["punch_width"]


# ------------------------------------------------------------------------------------------
# Fits (same least squares as src/study/fit.cpp)
# ------------------------------------------------------------------------------------------


def fit_line(u, v):
    """v = b + m u by least squares: (m, b, se_m, se_b); se NaN for n = 2."""
    u = np.asarray(u, dtype=float)
    v = np.asarray(v, dtype=float)
    n = len(u)
    ub, vb = u.mean(), v.mean()
    suu = float(np.sum((u - ub) ** 2))
    if not suu > n * 1e-24 * max(1.0, float(np.max(np.abs(u))) ** 2):
        raise Skip("all abscissae equal: the exponent is undetermined")
    m = float(np.sum((u - ub) * (v - vb))) / suu
    b = vb - m * ub
    if n > 2:
        var = float(np.sum((v - b - m * u) ** 2)) / (n - 2)
        return m, b, math.sqrt(var / suu), math.sqrt(var * (1.0 / n + ub * ub / suu))
    return m, b, math.nan, math.nan


def fit_power_law(d, y, d0):
    """y = y0 (d/d0)^s: (y0, s, se_s)."""
    m, b, se_m, _ = fit_line(np.log(np.asarray(d) / d0), np.log(np.asarray(y)))
    return math.exp(b), m, se_m


def fit_profile(x, p, a, frac):
    """Eq. 9, p = C (a^2 - x^2)^-lambda over |x| < frac a: (lambda, se, C, mask)."""
    x = np.asarray(x, dtype=float)
    p = np.asarray(p, dtype=float)
    mask = np.abs(x) < frac * a
    if np.count_nonzero(mask) < 2:
        raise Skip(f"fewer than 2 profile points with |x| < {frac:g} a")
    if np.any(p[mask] <= 0):
        raise Skip("non-positive von Mises stress inside the fitting window")
    xm = x[mask]
    m, b, se_m, _ = fit_line(np.log((a - xm) * (a + xm)), np.log(p[mask]))
    return -m, se_m, math.exp(b), mask


def pm(value, err, digits=3):
    """'0.402 ± 0.006' (or just the value when the error is undefined)."""
    if err is None or not math.isfinite(err):
        return f"{value:.{digits}f}"
    return f"{value:.{digits}f} ± {err:.{digits}f}"


def fmt_e(e):
    return f"{e:g}"


# ------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------


def style_log_axes(ax):
    """Plain-number tick labels on log axes; 1-2-5 ticks, or linear ticks within a decade."""
    fig = ax.get_figure()
    fig.canvas.draw()  # settle the limits
    fmt = matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:.4g}")
    for axis, lim, log in ((ax.xaxis, ax.get_xlim(), ax.get_xscale() == "log"),
                           (ax.yaxis, ax.get_ylim(), ax.get_yscale() == "log")):
        if not log:
            continue
        lo, hi = sorted(lim)
        if math.log10(hi / lo) < 1.0:
            axis.set_major_locator(matplotlib.ticker.MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
        else:
            axis.set_major_locator(matplotlib.ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(fmt)
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.grid(True, which="major", alpha=0.3)


def hex_sites(d, x_lo, x_hi, y_lo, y_hi, bodies):
    """Lattice sites of mcafrac's punch_sample (src/core/geometry.cpp) inside a window.

    Row j, column k sits at (d/2 + k d + (j odd ? d/2 : 0), d/2 + j (sqrt(3)/2) d); a site
    belongs to a body rectangle when x_min < x < x_max and y_min <= y < y_max (tol 1e-9 d).
    Returns a list of (x, y, body index)."""
    h = 0.5 * math.sqrt(3.0) * d
    tol = 1e-9 * d
    out = []
    j_lo = int(math.floor((y_lo - 0.5 * d) / h)) - 1
    j_hi = int(math.ceil((y_hi - 0.5 * d) / h)) + 2
    for j in range(j_lo, j_hi):
        y = 0.5 * d + j * h
        shift = 0.5 * d if j % 2 else 0.0
        for k in range(int(math.floor((x_lo - d) / d)) - 1, int(math.ceil(x_hi / d)) + 2):
            x = 0.5 * d + k * d + shift
            if not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
                continue
            for b, (x0, x1, y0, y1) in enumerate(bodies):
                if x > x0 + tol and x < x1 - tol and y >= y0 - tol and y < y1 - tol:
                    out.append((x, y, b))
                    break
    return out


def smallest_element_size(data):
    sizes = json_value(data, "element_sizes")
    if sizes is None:
        sizes = json_value(data, "element_size")
    if isinstance(sizes, (int, float)):
        sizes = [sizes]
    if isinstance(sizes, list):
        vals = [float(s) for s in sizes if isinstance(s, (int, float)) and s > 0]
        if vals:
            return min(vals), "study.json"
    for name in ("strength.csv", "runs.csv"):
        try:
            rows = read_table(os.path.join(OPTS.dir, name), ["d"])
            vals = [num(r, "d", name) for r in rows]
            vals = [v for v in vals if v > 0]
            if vals:
                return min(vals), name
        except Skip:
            pass
    return None, None


def fig1_sample(notes):
    data = study_json()
    geo = {}
    source = "study.json"
    for key, default in DEFAULT_GEOMETRY.items():
        v = json_value(data, key)
        if isinstance(v, (int, float)) and v > 0:
            geo[key] = float(v)
        else:
            geo[key] = default
            source = "the paper's dimensions (defaults)"
    W, H = geo["half_space_width"], geo["half_space_height"]
    pw, ph = geo["punch_width"], geo["punch_height"]
    a0 = 0.5 * pw
    d, d_source = smallest_element_size(data)
    mm = 1e3

    fig, ax = plt.subplots(figsize=(9.0, 6.4))
    ax.add_patch(
        matplotlib.patches.Rectangle(
            (-0.5 * W * mm, 0), W * mm, H * mm, fc="#c6dbef", ec="k", label="half-space (E_half)"
        )
    )
    ax.add_patch(
        matplotlib.patches.Rectangle(
            (-a0 * mm, H * mm), pw * mm, ph * mm, fc="#fdd0a2", ec="k", label="punch (E_punch)"
        )
    )
    arrow = dict(arrowstyle="<->", color="k", lw=0.8, shrinkA=0, shrinkB=0)
    g = 0.05 * H * mm  # annotation offset
    top = (H + ph) * mm
    ax.annotate("", (-0.5 * W * mm, -g), (0.5 * W * mm, -g), arrowprops=arrow)
    ax.text(0, -1.3 * g, f"W = {W * mm:g} mm", ha="center", va="top")
    xl = -0.5 * W * mm - g
    ax.annotate("", (xl, 0), (xl, H * mm), arrowprops=arrow)
    ax.text(xl - 0.3 * g, 0.5 * H * mm, f"H = {H * mm:g} mm", ha="right", va="center", rotation=90)
    ax.annotate("", (-a0 * mm, top + 1.6 * g), (a0 * mm, top + 1.6 * g), arrowprops=arrow)
    ax.text(0, top + 1.9 * g, f"2a0 = {pw * mm:g} mm", ha="center", va="bottom")
    xr = a0 * mm + g
    ax.annotate("", (xr, H * mm), (xr, top), arrowprops=arrow)
    ax.text(xr + 0.4 * g, (H + 0.5 * ph) * mm, f"h = {ph * mm:g} mm", ha="left", va="center")
    for xa in (-0.6 * a0 * mm, 0.0, 0.6 * a0 * mm):
        ax.annotate("", (xa, top + 1.0 * g), (xa, top),
                    arrowprops=dict(arrowstyle="->", color="C3", lw=1.2, shrinkA=0, shrinkB=0))
    ax.plot([], [], ls="none", marker=r"$\uparrow$", color="C3", ms=9,
            label="loading: velocity of the punch top (tension ↑ or shear →)")
    ax.set_xlim(-0.5 * W * mm - 4 * g, 0.5 * W * mm + g)
    ax.set_ylim(-4 * g, top + 4 * g)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    caption = (
        f"Sample layout ({source}): half-space {W * mm:g} × {H * mm:g} mm, "
        f"punch {pw * mm:g} × {ph * mm:g} mm"
    )
    if d is not None:
        bodies = [(-0.5 * W, 0.5 * W, 0.0, H), (-a0, a0, H, H + ph)]
        half = 6.0 * d
        x_lo, x_hi, y_lo, y_hi = a0 - half, a0 + half, H - half, H + half
        sites = hex_sites(d, x_lo - d, x_hi + d, y_lo - d, y_hi + d, bodies)
        axins = ax.inset_axes([1.17, 0.15, 0.75, 0.75])
        colors = ["#6baed6", "#fd8d3c"]
        for x, y, b in sites:
            axins.add_patch(
                matplotlib.patches.Circle(
                    (x * mm, y * mm), 0.5 * d * mm, fc=colors[b], ec="k", lw=0.4
                )
            )
        for x0, x1, y0, y1 in bodies:
            axins.add_patch(
                matplotlib.patches.Rectangle(
                    (x0 * mm, y0 * mm),
                    (x1 - x0) * mm,
                    (y1 - y0) * mm,
                    fill=False,
                    ec="k",
                    ls="--",
                    lw=0.8,
                )
            )
        axins.set_xlim(x_lo * mm, x_hi * mm)
        axins.set_ylim(y_lo * mm, y_hi * mm)
        axins.set_aspect("equal")
        axins.set_xlabel("x (mm)", fontsize=8)
        axins.set_ylabel("y (mm)", fontsize=8)
        axins.tick_params(labelsize=7)
        axins.set_title(f"punch corner, d = {d * mm:g} mm", fontsize=9)
        ax.indicate_inset_zoom(axins, edgecolor="r")
        ax.plot([], [], "o", mfc="w", mec="k", label=f"elements (discs), d = {d * mm:g} mm (zoom)")
        caption += (
            "; zoom on the hexagonal packing at the punch corner for the smallest "
            f"d = {d * mm:g} mm"
        )
        if d_source != "study.json":
            notes.append(f"element size for the zoom taken from {d_source}")
    else:
        notes.append(
            "no element size found (study.json element_sizes, strength.csv, runs.csv): no zoom"
        )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8)
    ax.set_title("Sample: elastic punch bonded to an elastic half-space (paper Fig. 1)")
    return fig, caption + "."


def strength_figure(mode, notes):
    symbol = "s" if mode == "tension" else "q"
    eq = "6" if mode == "tension" else "7"
    name = "strength.csv"
    rows = read_table(os.path.join(OPTS.dir, name), STRENGTH_COLUMNS)
    rows = [r for r in rows if r["mode"] == mode]
    if not rows:
        raise Skip(f"{name} has no rows with mode = {mode}")
    series = {}
    for r in rows:
        e, d, y, lam = (num(r, c, name) for c in ("e", "d", "strength_Pa", "size_exponent"))
        if d <= 0 or y <= 0:
            notes.append(
                f"{name} line {r['_line']}: non-positive d or strength left out of the log-log plot"
            )
            continue
        key = (ekey(e), is_rerun(lam), float(f"{lam:.10g}") if is_rerun(lam) else 0.0)
        series.setdefault(key, []).append((d, y))
    if not series:
        raise Skip(f"{name} has no positive {mode} strengths")
    table1 = {}
    try:
        for r in read_table(os.path.join(OPTS.dir, "table1.csv"), ["e", "mode", "exponent"]):
            if r["mode"] == mode:
                table1[ekey(num(r, "e", "table1.csv"))] = num(r, "exponent", "table1.csv")
    except Skip:
        pass

    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    e_values = sorted({k[0] for k in series})
    fits = []
    for (e, rerun, lam), pts in sorted(series.items()):
        color = colors[e_values.index(e) % len(colors)]
        pts.sort()
        d = np.array([p[0] for p in pts])
        y = np.array([p[1] for p in pts])
        if rerun:
            ax.plot(d * 1e3, y / 1e6, "s--", color=color, mfc="none", ms=7, lw=0.8,
                    label=f"e = {fmt_e(e)}, Eq. 12 rerun (λ = {lam:g})" + slope_note(d, y, symbol))
            continue
        label = f"e = {fmt_e(e)}: constant threshold"
        ax.plot(d * 1e3, y / 1e6, "o", color=color, ms=6, label=label)
        if len(set(d)) >= 2:
            d0 = math.exp(float(np.mean(np.log(d))))
            y0, s, se = fit_power_law(d, y, d0)
            dd = np.geomspace(d.min(), d.max(), 50)
            ax.plot(dd * 1e3, y0 * (dd / d0) ** s / 1e6, "-", color=color,
                    label=f"e = {fmt_e(e)}: fit {symbol} = {pm(s, se)} ({len(d)} points)")
            fits.append(f"e = {fmt_e(e)}: {symbol} = {pm(s, se)}")
            if e in table1 and abs(table1[e] - s) > 1e-5:
                notes.append(f"table1.csv gives {symbol} = {table1[e]:.6g} for e = {fmt_e(e)}, "
                             f"this fit {s:.6g} (different points?)")
            paper = paper_exponent(e, mode)
            if OPTS.paper_table and paper is not None:
                ax.plot(dd * 1e3, y0 * (dd / d0) ** paper / 1e6, ":", color=color, lw=1.5,
                        label=f"paper Table 1, e = {fmt_e(e)}: {symbol} = {paper:.2f}")
        else:
            notes.append(f"e = {fmt_e(e)}: one size only, no power-law fit")
    ax.set_xscale("log")
    ax.set_yscale("log")
    style_log_axes(ax)
    ax.set_xlabel("element size d (mm)")
    ax.set_ylabel(f"{'tensile' if mode == 'tension' else 'shear'} strength (MPa)")
    ax.legend(fontsize=8)
    fig_no = 2 if mode == "tension" else 3
    ax.set_title(f"Contact {mode} strength vs element size (paper Fig. {fig_no}, Eq. {eq})")
    caption = (f"{'Tensile' if mode == 'tension' else 'Shear'} strength vs element size, log-log, "
               f"with least-squares power laws σ ∝ d^{symbol} (Eq. {eq})")
    if fits:
        caption += ": " + "; ".join(fits)
    return fig, caption + "."


def slope_note(d, y, symbol):
    if len(set(d)) < 2:
        return ""
    _, s, se = fit_power_law(d, y, math.exp(float(np.mean(np.log(d)))))
    return f", slope {pm(s, se)}"


def paper_exponent(e, mode):
    for pe, (s, q) in PAPER_TABLE1.items():
        if abs(pe - e) <= 1e-9 * pe:
            return s if mode == "tension" else q
    return None


def profile_rows():
    name = "profiles.csv"
    rows = read_table(os.path.join(OPTS.dir, name), PROFILE_COLUMNS)
    data = {}
    for r in rows:
        e, d, x, p, s = (num(r, c, name) for c in PROFILE_COLUMNS)
        data.setdefault(ekey(e), {}).setdefault(d, []).append((x, p, s))
    e = choose_e(list(data))
    return e, {d: sorted(pts) for d, pts in data[e].items()}, len(data) > 1


def choose_e(values):
    """e = 1 when present, else the value closest to 1 on a log scale."""
    return min(values, key=lambda e: (abs(math.log(e)) if e > 0 else math.inf, e))


def fig4_profiles(notes):
    e, profiles, several = profile_rows()
    if several:
        notes.append(f"profiles.csv holds several e; drawing e = {fmt_e(e)}")
    a = punch_half_width()
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    # Nominal stress of each profile (one value per run; the study samples each run when its
    # load crosses the same target, so the values agree to within the load increment).
    nominal = {d: float(np.mean([p[2] for p in pts])) for d, pts in profiles.items()}
    n_lo, n_hi = min(nominal.values()), max(nominal.values())
    common = n_lo > 0 and n_hi / n_lo - 1 < 0.02
    for d in sorted(profiles, reverse=True):
        pts = profiles[d]
        x = np.array([p[0] for p in pts])
        vm = np.array([p[1] for p in pts])
        label = f"d = {d * 1e3:g} mm" + ("" if common else f" (nominal {nominal[d] / 1e6:.3g} MPa)")
        ax.plot(x * 1e3, vm / 1e6, ".-", ms=4, lw=0.9, label=label)
    for sign in (-1, 1):
        label = "punch edge |x| = a" if sign > 0 else None
        ax.axvline(sign * a * 1e3, color="0.4", ls="--", lw=0.8, label=label)
    ax.set_xlabel("x along the half-space surface (mm)")
    ax.set_ylabel("von Mises stress (MPa)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    if common:
        mean = float(np.mean(list(nominal.values())))
        load = f"nominal stress {'≈ ' if n_hi > n_lo else ''}{mean / 1e6:.3g} MPa"
    else:
        load = "nominal stresses as labelled"
        notes.append(f"profiles differ in nominal stress ({n_lo / 1e6:.3g}–{n_hi / 1e6:.3g} MPa)")
    ax.set_title(f"Surface von Mises stress under the punch, e = {fmt_e(e)}, {load} (paper Fig. 4)")
    sizes = ", ".join(f"{d * 1e3:g}" for d in sorted(profiles, reverse=True))
    return fig, (
        f"von Mises stress of the half-space surface elements vs x at {load}, e = {fmt_e(e)}, "
        f"d = {sizes} mm; the punch occupies |x| < a = {a * 1e3:g} mm."
    )


def fig5_profile_fit(notes):
    e, profiles, _ = profile_rows()
    a = punch_half_width()
    frac = OPTS.x_max_fraction
    d = min(profiles)
    pts = profiles[d]
    x = np.array([p[0] for p in pts])
    p = np.array([p[1] for p in pts])
    lam, se, c, mask = fit_profile(x, p, a, frac)
    # Normalisation of Fig. 5: the value at the centre = mean of the points nearest x = 0.
    ax0 = np.abs(x)
    centre = ax0 <= ax0.min() + 1e-9 * a
    pc = float(np.mean(p[centre]))
    if pc <= 0:
        raise Skip("non-positive von Mises stress at the centre")
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    show = ax0 < 1.2 * a
    label = f"d = {d * 1e3:g} mm, fitted (|x| < {frac:g} a)"
    ax.plot(x[mask] * 1e3, p[mask] / pc, "o", ms=4, label=label)
    out = show & ~mask
    if np.any(out):
        ax.plot(x[out] * 1e3, p[out] / pc, "o", ms=4, mfc="none", color="0.5",
                label="not fitted (edge, outside)")
    xx = np.linspace(-frac * a, frac * a, 400)
    ax.plot(xx * 1e3, c * (a * a - xx * xx) ** (-lam) / pc, "-", color="C3",
            label=f"Eq. 9 fit: λ = {pm(lam, se)} ({int(mask.sum())} points)")
    if OPTS.paper_table:
        p0_fit = c * a ** (-2 * lam) / pc  # fitted centre value, so the curves share p(0)
        ax.plot(xx * 1e3, p0_fit * (1 - (xx / a) ** 2) ** (-PAPER_LAMBDA), ":", color="k",
                label=f"paper: λ ≈ {PAPER_LAMBDA}")
        if abs(e - 1.0) < 1e-9:
            ax.plot(xx * 1e3, p0_fit * (1 - (xx / a) ** 2) ** (-RAO_LAMBDA_E1), "--", color="0.4",
                    label=f"Rao Eq. 11 (e = 1): λ = {RAO_LAMBDA_E1}")
    for sign in (-1, 1):
        ax.axvline(sign * a * 1e3, color="0.6", ls="--", lw=0.7)
    ax.set_xlabel("x (mm), punch centre at 0")
    ax.set_ylabel("normalised von Mises stress p(x)/p(0) (1)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Normalised stress under the punch and Eq. 9 fit, e = {fmt_e(e)} (paper Fig. 5)")
    return fig, (
        f"Normalised von Mises stress p(x)/p(0) under the punch for the smallest "
        f"d = {d * 1e3:g} mm (p(0): the element(s) nearest the centre) with the fit of Eq. 9, "
        f"p ∝ (a² − x²)^−λ over |x| < {frac:g} a: λ = {pm(lam, se)}, "
        f"rms deviation {rms_rel(x[mask], p[mask], a, lam, c) * 100:.1f} % "
        f"(paper: λ ≈ {PAPER_LAMBDA}; Rao's Eq. 11 for e = 1: {RAO_LAMBDA_E1})."
    )


def rms_rel(x, p, a, lam, c):
    return float(np.sqrt(np.mean((c * (a * a - x * x) ** (-lam) / p - 1) ** 2)))


def fig6a_loading(notes):
    name = "runs.csv"
    rows = read_table(os.path.join(OPTS.dir, name), RUNS_COLUMNS)
    reruns = []
    for r in rows:
        lam = num(r, "size_exponent", name)
        if is_rerun(lam):
            reruns.append((r, ekey(num(r, "e", name)), num(r, "d", name), lam))
    if not reruns:
        raise Skip(f"{name} lists no mesh-dependent runs (size_exponent ≠ 0)")
    modes = {r["mode"] for r, *_ in reruns}
    mode = "tension" if "tension" in modes else sorted(modes)[0]
    e = choose_e([e for r, e, *_ in reruns if r["mode"] == mode])
    chosen = sorted(((d, r, lam) for r, ee, d, lam in reruns if r["mode"] == mode and ee == e),
                    key=lambda t: -t[0])
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    drawn, lams = [], set()
    for d, r, lam in chosen:
        if r["status"].lower() not in DONE_STATUSES:
            notes.append(f"run {r['name']}: status {r['status']!r}, curve left out")
            continue
        path = os.path.join(OPTS.dir, "runs", r["name"], "load.csv")
        try:
            load = read_table(path, ["displacement_m", "nominal_stress_Pa"])
        except Skip as exc:
            notes.append(f"run {r['name']}: {exc}, curve left out")
            continue
        lname = os.path.relpath(path, OPTS.dir)
        u = np.array([num(x, "displacement_m", lname) for x in load])
        s = np.array([num(x, "nominal_stress_Pa", lname) for x in load])
        label = f"d = {d * 1e3:g} mm (peak {s.max() / 1e6:.4g} MPa)"
        (line,) = ax.plot(u * 1e6, s / 1e6, "-", lw=1.0, label=label)
        i = int(np.argmax(s))
        ax.plot(u[i] * 1e6, s[i] / 1e6, "o", color=line.get_color(), ms=4)
        drawn.append(d)
        lams.add(lam)
    if not drawn:
        raise Skip(
            f"no loading diagram could be read for the mesh-dependent {mode} runs "
            f"at e = {fmt_e(e)}"
        )
    lam_text = ", ".join(f"{v:g}" for v in sorted(lams))
    ax.set_xlabel("displacement of the punch top (µm)")
    ax.set_ylabel(f"nominal {'tensile' if mode == 'tension' else 'shear'} stress (MPa)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        f"Loading diagrams with Y(d) = Y0 (d0/d)^λ, λ = {lam_text}: {mode}, e = {fmt_e(e)} "
        "(paper Fig. 6a)"
    )
    sizes = ", ".join(f"{d * 1e3:g}" for d in drawn)
    return fig, (
        f"Loading diagrams (nominal stress vs displacement) of the mesh-dependent rerun "
        f"(Eq. 12, λ = {lam_text}), {mode}, e = {fmt_e(e)}, d = {sizes} mm; dots mark the peaks "
        "(strengths)."
    )


def fig6b_deviation(notes):
    groups = {}
    path = os.path.join(OPTS.dir, "invariance.csv")
    if os.path.isfile(path):
        name = "invariance.csv"
        for r in read_table(path, ["mode", "e", "d", "strength_Pa", "deviation"]):
            groups.setdefault((r["mode"], ekey(num(r, "e", name))), []).append(
                (num(r, "d", name), num(r, "strength_Pa", name), num(r, "deviation", name)))
        for key, pts in groups.items():
            y = np.array([p[1] for p in pts])
            dev = np.array([p[2] for p in pts])
            if y.mean() != 0 and np.max(np.abs((y - y.mean()) / y.mean() - dev)) > 1e-6:
                notes.append(
                    f"invariance.csv: {key[0]}, e = {fmt_e(key[1])}: deviation column differs "
                    "from (strength − mean)/mean of its rows"
                )
        source = "invariance.csv"
    else:
        name = "strength.csv"
        try:
            rows = read_table(os.path.join(OPTS.dir, name), STRENGTH_COLUMNS)
        except Skip as exc:
            raise Skip(f"invariance.csv not found, and no fallback: {exc}") from None
        for r in rows:
            if is_rerun(num(r, "size_exponent", name)):
                groups.setdefault((r["mode"], ekey(num(r, "e", name))), []).append(
                    (num(r, "d", name), num(r, "strength_Pa", name)))
        if not groups:
            raise Skip("invariance.csv not found and strength.csv has no mesh-dependent rows")
        for key, pts in groups.items():
            y = np.array([p[1] for p in pts])
            dev = (y - y.mean()) / y.mean()
            groups[key] = [(p[0], p[1], float(v)) for p, v in zip(pts, dev)]
        notes.append(
            "invariance.csv not found: deviations computed from the rerun rows of strength.csv"
        )
        source = "strength.csv"
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    ax.axhspan(-2, 2, color="C2", alpha=0.12, label="±2 % (paper)")
    ax.axhspan(-1, 1, color="C2", alpha=0.25, label="±1 % (goal)")
    ax.axhline(0, color="k", lw=0.6)
    markers = {"tension": "o", "shear": "s"}
    worst = []
    dmin, dmax, dev_max = math.inf, 0.0, 0.0
    for (mode, e), pts in sorted(groups.items()):
        pts.sort()
        d = np.array([p[0] for p in pts])
        dev = np.array([p[2] for p in pts]) * 100
        m = float(np.max(np.abs(dev)))
        worst.append(f"{mode}, e = {fmt_e(e)}: max |deviation| {m:.2f} %")
        ax.plot(d * 1e3, dev, markers.get(mode, "^") + "-", ms=6, lw=0.8,
                label=f"{mode}, e = {fmt_e(e)} (max |dev| {m:.2f} %)")
        dmin, dmax, dev_max = min(dmin, d.min()), max(dmax, d.max()), max(dev_max, m)
    ax.set_xscale("log")
    style_log_axes(ax)
    lim = max(3.0, 1.15 * dev_max)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("element size d (mm)")
    ax.set_ylabel("deviation of strength from the mean (%)")
    ax.legend(fontsize=8)
    ax.set_title(
        "Mesh-dependent criterion (Eq. 12): strength deviation from the mean (paper Fig. 6b)"
    )
    return fig, (
        "Deviation of the strength of the mesh-dependent rerun from its mean vs element size, "
        f"in % (from {source}), with the ±1 % goal and the paper's ±2 % bands: "
        + "; ".join(worst)
        + "."
    )


# ------------------------------------------------------------------------------------------
# Driver
# ------------------------------------------------------------------------------------------


def save(fig, path):
    """Write a PNG atomically: a temporary file in the same directory, then rename."""
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", suffix=".png", dir=os.path.dirname(path))
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=150, bbox_inches="tight")
        os.chmod(tmp, 0o666 & ~UMASK)  # mkstemp creates 0600; give the usual file mode
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text_atomic(path, text):
    fd, tmp = tempfile.mkstemp(prefix=".tmp_", suffix=".md", dir=os.path.dirname(path))
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o666 & ~UMASK)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def figures_md(results):
    lines = []  # no heading: the study's report.md includes this list under its own heading
    for fname, ok, text in results:
        if ok:
            lines.append(f"- [{fname}]({fname}): {text}")
        else:
            lines.append(f"- {fname}: not produced ({text})")
    if OPTS.paper_table:
        lines += ["", "Paper, Table 1 (Dimaki et al. 2018):", "", "| e | s (tension) | q (shear) |",
                  "|---|---|---|"]
        for e, (s, q) in sorted(PAPER_TABLE1.items()):
            lines.append(f"| {fmt_e(e)} | {s:.2f} | {q:.2f} |")
        lines += ["", f"Paper, Eq. 9 fit of the von Mises profile (Fig. 5): λ ≈ {PAPER_LAMBDA}; "
                  f"Rao's Eq. 11 for e = 1: λ = {RAO_LAMBDA_E1}."]
    return "\n".join(lines) + "\n"


def parse_args(argv):
    p = argparse.ArgumentParser(description="Figures of an mcafrac size study (paper Figs. 1-6).")
    p.add_argument("dir", help="study directory (strength.csv, profiles.csv, runs.csv, ...)")
    p.add_argument("--paper-table", action="store_true",
                   help="add the paper's Table 1, λ = 0.39 and Rao's λ for comparison")
    p.add_argument("--a", type=float, default=None,
                   help="punch half-width a in m (default: punch_width/2 of study.json, else 0.01)")
    p.add_argument("--x-max-fraction", type=float, default=0.95,
                   help="Eq. 9 fit window |x| < F a (default 0.95, as fit_punch_profile)")
    opts = p.parse_args(argv)
    if opts.a is not None and not (math.isfinite(opts.a) and opts.a > 0):
        p.error("--a must be positive")
    if not (0 < opts.x_max_fraction <= 1):
        p.error("--x-max-fraction must be in (0, 1]")
    return opts


def main(argv):
    global OPTS, np, matplotlib, plt
    OPTS = parse_args(argv)
    if not os.path.isdir(OPTS.dir):
        print(f"study_report: {OPTS.dir}: not a directory; no figures written", file=sys.stderr)
        return 1
    try:
        import numpy as np
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.patches  # noqa: F401
        import matplotlib.pyplot as plt
        import matplotlib.ticker  # noqa: F401
    except ImportError as exc:
        print(f"study_report: cannot import numpy/matplotlib ({exc}); no figures written "
              "(Debian: apt-get install python3-numpy python3-matplotlib)", file=sys.stderr)
        return 1
    makers = {
        "fig1_sample.png": fig1_sample,
        "fig2_tension_strength.png": lambda notes: strength_figure("tension", notes),
        "fig3_shear_strength.png": lambda notes: strength_figure("shear", notes),
        "fig4_profiles.png": fig4_profiles,
        "fig5_profile_fit.png": fig5_profile_fit,
        "fig6a_loading.png": fig6a_loading,
        "fig6b_deviation.png": fig6b_deviation,
    }
    results = []
    for fname in FIGURES:
        out = os.path.join(OPTS.dir, fname)
        notes = []
        try:
            fig, caption = makers[fname](notes)
            save(fig, out)
            results.append((fname, True, caption))
            print(f"wrote {fname}")
        except Exception as exc:  # one figure's failure must not stop the others
            reason = str(exc) if isinstance(exc, Skip) else f"{type(exc).__name__}: {exc}"
            stale = ""
            if os.path.exists(out):
                os.remove(out)
                stale = f" (removed the stale {fname})"
            print(f"{fname}: skipped: {reason}{stale}", file=sys.stderr)
            results.append((fname, False, reason))
        finally:
            plt.close("all")
        for n in notes:
            print(f"{fname}: note: {n}", file=sys.stderr)
    written = sum(1 for _, ok, _ in results if ok)
    try:
        write_text_atomic(os.path.join(OPTS.dir, "figures.md"), figures_md(results))
    except OSError as exc:
        print(f"study_report: cannot write figures.md: {exc}", file=sys.stderr)
    print(f"study_report: wrote {written} of {len(FIGURES)} figures into {OPTS.dir}")
    return 0 if written > 0 else 1


OPTS = None
np = matplotlib = plt = None
UMASK = os.umask(0)
os.umask(UMASK)

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
