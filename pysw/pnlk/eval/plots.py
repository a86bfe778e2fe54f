"""The evaluation figures (matplotlib, Agg): errors against theta (the paper's Fig. 7), against
the word width W (Fig. 11), and time against N with its breakdown (Figs. 9 and 10)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..registration.methods import method_from_name, parse_method

#: Smallest error drawn on the log axes (exact results would otherwise vanish).
FLOOR = {"rot": 1e-5, "trans": 1e-7}


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("plots need matplotlib: pip install 'pnlk[eval]'") from None
    return plt


#: One colour and marker per method (its command-line key), the same in every figure.
_STYLE_KEYS = {
    "float": ("C0", "o"), "torch": ("C7", "P"), "fixed32": ("C1", "s"), "fixed20": ("C2", "D"),
    "rtl32": ("C4", "*"), "icp": ("C3", "^"), "icp-centered": ("C5", "v"), "icp-brute": ("C6", "<"),
    "fixed16": ("C9", "X"), "fixed24": ("C8", "p"), "fixed28": ("C6", "h"),
    "icp-plane": ("C8", ">"),
}
_STYLES: dict[str, tuple[str, str]] = {}


def _styles() -> dict[str, tuple[str, str]]:
    """The styles by CSV label (pnlk.registration.methods names each key once)."""
    if not _STYLES:
        _STYLES.update({parse_method(k).name: v for k, v in _STYLE_KEYS.items()})
    return _STYLES


def _is_icp(name: str) -> bool:
    try:
        return method_from_name(name).kind == "icp"
    except InputError:
        return False


def _style(i: int, name: str) -> dict:
    """A method's line: its colour and marker; ICP dashed; PointNetLK inside a pipeline
    (``pointnetlk-float+clean+refine``) in its backend's colour, thick, with stars."""
    markers = "osD^vP*X<>"
    base, staged = name.split("+")[0], "+" in name
    if name.startswith("rtl-projected"):
        color, marker = "C4", "*"
    else:
        color, marker = _styles().get(base, (f"C{(i + 8) % 10}", markers[i % len(markers)]))
    if staged:
        marker = "*"
    return {"marker": marker, "ms": 9 if marker == "*" else 5, "lw": 2.6 if staged else 1.6,
            "ls": "--" if _is_icp(name) else "-", "color": color}


def plot_errors_vs_angle(summary: dict, methods: list, path: str | os.PathLike,
                         title: str, shares: bool = False) -> Path:
    """2 x 2: median (top) and mean (bottom) rotation / translation error against theta; with
    ``shares``, a third row: the share of pairs registered within 2 and within 1 degree.

    ``summary``: :func:`pnlk.eval.runner.summarize` by angle; ``methods``: Method objects in
    legend order.
    """
    plt = _plt()
    rows = 3 if shares else 2
    fig, axes = plt.subplots(rows, 2, figsize=(11, 4 * rows), sharex=True)
    angles = sorted({a for (_, a) in summary})
    for col, (what, unit) in enumerate((("rot", "rotation error [deg]"),
                                        ("trans", "translation error [unit-cube units]"))):
        for row, stat in enumerate(("median", "mean")):
            ax = axes[row, col]
            for i, m in enumerate(methods):
                pts = sorted((a, v[f"{what}_{stat}"], v["n"]) for (name, a), v in summary.items()
                             if name == m.name)
                if not pts:
                    continue
                x = [p[0] for p in pts]
                y = [max(p[1], FLOOR[what]) for p in pts]
                n = min(p[2] for p in pts)
                ax.plot(x, y, label=f"{m.label} (n={n}/angle)", **_style(i, m.name))
            ax.set_yscale("log")
            ax.set_ylabel(f"{stat} {unit}")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xticks(angles, [f"{a:g}" for a in angles], fontsize=8)
    if shares:
        for col, (key, deg) in enumerate((("ok_2deg", 2), ("ok_1deg", 1))):
            ax = axes[2, col]
            for i, m in enumerate(methods):
                pts = sorted((a, v[key]) for (name, a), v in summary.items() if name == m.name)
                if pts:
                    ax.plot([p[0] for p in pts], [p[1] for p in pts], **_style(i, m.name))
            ax.set_ylim(-0.03, 1.03)
            ax.set_ylabel(f"share registered (rotation error < {deg} deg)")
            ax.grid(True, alpha=0.3)
            ax.set_xticks(angles, [f"{a:g}" for a in angles], fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel(r"initial rotation angle $\theta$ [deg]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    ncol = 2 if max((len(t) for t in labels), default=0) > 45 else 3
    fig.legend(handles, labels, fontsize=8, loc="lower center", ncol=ncol, frameon=False)
    fig.suptitle(f"{title}\n(log axes: errors below {FLOOR['rot']:g} deg / {FLOOR['trans']:g} "
                 "are drawn at that floor)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07 if rows == 2 else 0.05, 1, 0.97))
    return _save(fig, path, tight=True)        # long labels: keep every legend entry in the image


def plot_errors_vs_bits(summary: dict, bits: list[int], angles: list[float], float_name: str | None,
                        path: str | os.PathLike, title: str,
                        mixed: list[tuple[str, str, int]] = ()) -> Path:
    """Top: median errors against theta, one line per W, per mixed format (dashed) and float.
    Bottom: median errors against W, one line per theta; a mixed format (``mixed``: method name,
    label, W_a) is a star at its W_a, in its theta's colour, labelled once."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    names = [(parse_method(f"fixed{w}").name, f"fixed W={w}") for w in bits]
    names += [(name, f"fixed {label}") for name, label, _ in mixed]
    if float_name:
        names.append((float_name, "float (reference)"))
    mixed_names = {name for name, _, _ in mixed}
    for col, (what, unit) in enumerate((("rot", "median rotation error [deg]"),
                                        ("trans", "median translation error [unit-cube units]"))):
        ax = axes[0, col]
        for i, (name, label) in enumerate(names):
            pts = sorted((a, v[f"{what}_median"]) for (n, a), v in summary.items() if n == name)
            if pts:
                st = _style(i, name)
                if name == float_name:
                    st.update(color="k", ls=":", marker="")
                elif name in mixed_names:
                    st.update(ls="--", marker="*", ms=8)
                ax.plot([p[0] for p in pts], [max(p[1], FLOOR[what]) for p in pts], label=label, **st)
        ax.set_xlabel(r"initial rotation angle $\theta$ [deg]")
        ax.set_ylabel(unit)
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi * 100)                  # room for the legend above the lines
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper center", ncol=3)
        ax = axes[1, col]
        for i, a in enumerate(angles):
            y = [summary.get((parse_method(f"fixed{w}").name, a), {}).get(f"{what}_median")
                 for w in bits]
            if all(v is None for v in y):
                continue
            xs = [w for w, v in zip(bits, y) if v is not None]
            st = _style(i, f"angle-{i}")
            ax.plot(xs, [max(v, FLOOR[what]) for v in y if v is not None],
                    label=rf"$\theta$ = {a:g} deg", **st)
            for j, (name, label, wa) in enumerate(mixed):
                v = summary.get((name, a), {}).get(f"{what}_median")
                if v is not None:
                    ax.plot([wa], [max(v, FLOOR[what])], ls="", marker="*", ms=10,
                            color=st["color"])
                    if i == 0:
                        ax.annotate(label, (wa, max(v, FLOOR[what])), fontsize=7,
                                    textcoords="offset points", xytext=(4, -10 - 8 * (j % 2)))
        ax.set_xlabel("word width W or W_a [bits]\n(lines: uniform, F = W/2 - 1; stars: mixed "
                      "formats, weights W_w)")    # two lines: one is wider than the panel
        ax.set_xticks(sorted(set(bits) | {wa for _, _, wa in mixed}))
        ax.set_ylabel(unit)
        ax.set_yscale("log")
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi * 100)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=4, loc="upper center")
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    return _save(fig, path)


def plot_time(rows: list[dict], path: str | os.PathLike, title: str, breakdown_n: int) -> Path:
    """Left: registration time against N (measured lines solid, projections dashed). Right:
    the breakdown at N = ``breakdown_n``, feature extraction vs the rest (stacked bars)."""
    plt = _plt()
    at = [r for r in rows if r["num_points"] == breakdown_n and r["time_s"] > 0]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, max(6.0, 2.5 + 0.55 * len(at))),
                                 gridspec_kw={"width_ratios": [1, 1.25]})
    methods = list(dict.fromkeys(r["method"] for r in rows))
    measured: dict[str, dict] = {}
    for i, m in enumerate(methods):
        rs = sorted((r for r in rows if r["method"] == m), key=lambda r: r["num_points"])
        proj = rs[0]["kind"] == "projection"
        if proj:
            # rtl-projected-<clock>MHz-<measured method>-fresh|reused: its measured line's
            # colour, dotted with stars, dash-dotted with hollow stars when the template is reused
            ref, _, tag = m.split("MHz-", 1)[-1].rpartition("-")
            st = dict(measured.get(ref) or _style(i, m))
            st.update(ls="-." if tag == "reused" else ":", marker="*", ms=9)
            if tag == "reused":
                st.update(mfc="none")
        else:
            st = measured[m] = _style(i, m)
        ax.plot([r["num_points"] for r in rs], [r["time_s"] for r in rs],
                label=rs[0]["label"] + (" [PROJECTION]" if proj else ""), **st)
    ax.set_xscale("log", base=2)
    sizes = sorted({r["num_points"] for r in rows})
    ax.set_xticks(sizes, [str(n) for n in sizes])
    ax.set_yscale("log")
    ax.set_xlabel("number of points N")
    ax.set_ylabel("time per registration [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=1)
    ax.set_title("registration time vs N (Fig. 9)", fontsize=10)

    labels = [_breakdown_label(r) for r in at]
    feat = np.array([100.0 * r["time_features_s"] / r["time_s"] for r in at])
    y = np.arange(len(at))[::-1]
    bx.barh(y, feat, color="C1", label="feature extraction (PointNet)")
    bx.barh(y, 100.0 - feat, left=feat, color="C0", label="the rest (J solve, updates; ICP: all)")
    for yi, r, f in zip(y, at, feat):
        if r["kind"] == "projection":
            bx.barh(yi, f, fill=False, hatch="//", edgecolor="0.25", lw=0)
        bx.text(101, yi, f"{_seconds(r['time_s'])}, {f:.0f}% features", va="center", fontsize=7)
    bx.set_yticks(y, labels, fontsize=7)
    bx.set_xlim(0, 135)
    bx.set_xticks([0, 25, 50, 75, 100])
    bx.set_xlabel("share of the registration time [%] (total on the right)")
    bx.set_title(f"time breakdown at N = {breakdown_n} (Fig. 10)", fontsize=10)
    bx.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.45, -0.14), ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return _save(fig, path, tight=True)      # long labels: keep every legend entry in the image


def _breakdown_label(r: dict) -> str:
    """A bar's label: the method, and for a projection the core and clock on a second line
    (its label is "core (<name>) at <f> MHz, <method>[, template reused]")."""
    if r["kind"] != "projection":
        return r["label"]
    head, _, rest = r["label"].partition(" MHz, ")
    return f"{rest}\n[PROJECTION: {head} MHz]" if rest else f"{r['label']}\n[PROJECTION]"


def _seconds(t: float) -> str:
    return f"{1e3 * t:.3g} ms" if t < 1.0 else f"{t:.3g} s"


def plot_variants(rows: list[dict], methods: list, path: str | os.PathLike, title: str) -> Path:
    """PointNetLK variants on the same pairs. Left: histogram of the extractions per registration
    (template + source passes); right: median rotation error against theta."""
    plt = _plt()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.5))
    top = max(int(r["extractor_calls"]) for r in rows)
    bins = np.arange(0.5, top + 1.5)
    width = 0.8 / max(len(methods), 1)
    for i, m in enumerate(methods):
        calls = np.array([int(r["extractor_calls"]) for r in rows if r["method"] == m.name])
        if not calls.size:
            continue
        h, _ = np.histogram(calls, bins=bins)
        st = _style(i, m.name)
        ax.bar(np.arange(1, top + 1) - 0.4 + (i + 0.5) * width, h, width=width, color=st["color"],
               label=f"{m.label}: mean {calls.mean():.1f}")
        angles = sorted({r["angle_deg"] for r in rows if r["method"] == m.name})
        med = [np.median([r["rot_err_deg"] for r in rows
                          if r["method"] == m.name and r["angle_deg"] == a]) for a in angles]
        bx.plot(angles, [max(v, FLOOR["rot"]) for v in med], label=m.label, **st)
    ax.set_xlabel("feature extractions per registration (template and its Jacobian + passes)")
    ax.set_ylabel("registrations")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    ax.grid(True, axis="y", alpha=0.3)
    bx.set_yscale("log")
    bx.set_xlabel(r"initial rotation angle $\theta$ [deg]")
    bx.set_ylabel("median rotation error [deg]")
    bx.grid(True, which="both", alpha=0.3)
    bx.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return _save(fig, path)


def _save(fig, path, tight: bool = False) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, **({"bbox_inches": "tight"} if tight else {}))
    plt.close(fig)
    return path


def plot_scans(summary: list[dict], methods: list, path: str | os.PathLike, title: str) -> Path:
    """Grouped bars per scan pair: rotation error (top) and translation error in mm (bottom),
    one bar per method; hatched where the method did not converge. ``summary``: the per-pair
    records of ``pnlk eval scans``."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(11, 8), sharex=True)
    x = np.arange(len(summary))
    width = 0.8 / max(len(methods) + 1, 1)
    for ax, key, unit, start in ((axes[0], "rot_err_deg", "rotation error [deg]", "gt_angle_deg"),
                                 (axes[1], "trans_err_mm", "translation error [mm]", "initial_trans_mm")):
        ax.bar(x - 0.4 + width / 2, [r[start] for r in summary], width, color="0.8",
               label="before registration")
        for i, m in enumerate(methods):
            vals = [max(r["methods"][m.name][key], FLOOR["rot"]) for r in summary]
            conv = [r["methods"][m.name]["converged"] == r["methods"][m.name]["runs"] for r in summary]
            st = _style(i, m.name)
            bars = ax.bar(x - 0.4 + (i + 1.5) * width, vals, width, color=st["color"], label=m.label)
            for b, c in zip(bars, conv):
                if not c:
                    b.set_hatch("//")
                    b.set_edgecolor("0.2")
        ax.set_yscale("log")
        ax.set_ylabel(unit)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[1].set_xticks(x, [r["pair"] for r in summary], fontsize=9)
    axes[1].set_xlabel("source scan -> template scan (hatched: not converged within the iterations)")
    # one legend for both panels, in a strip of the figure below them (a legend anchored to an
    # axis far outside it makes tight_layout leave a blank band between the panels)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=3, loc="lower center", frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    return _save(fig, path)
