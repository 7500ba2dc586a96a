"""Figures (matplotlib, Agg, PNG) readable without the code: one colour and legend entry
per alpha, titled with the problem's title, axes labelled."""

from __future__ import annotations

import io
import os
from collections.abc import Callable
from pathlib import Path

# cdoc draws with Agg whatever the environment says: a MPLBACKEND that names no backend
# (or one this machine lacks) would make matplotlib's import fail
_backend = os.environ.pop("MPLBACKEND", None)
try:
    import matplotlib
finally:
    if _backend is not None:
        os.environ["MPLBACKEND"] = _backend

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .store import write_atomic  # noqa: E402

DPI = 110


def _literal(text: str) -> str:
    """Text drawn as written: `$` would start matplotlib's mathtext, which fails on an
    unbalanced or unknown `$...$` in a user's title."""
    return text.replace("\\$", "$").replace("$", "\\$")


def _fitted(title: str, figure) -> str:
    """The title wrapped to the figure's width (about 11 characters an inch at the
    suptitle's size), so that a long one is not cut at the edges."""
    import textwrap

    width = max(20, int(11 * figure.get_figwidth()))
    return "\n".join(textwrap.wrap(title, width)) or title


def _alpha_label(alpha: float) -> str:
    return f"α = {alpha:g}"


def _spans_decades(values) -> bool:
    """Whether the positive values span more than two decades (then a log scale)."""
    positive = [float(v) for v in values if np.isfinite(v) and v > 0]
    return len(positive) > 1 and max(positive) > 100 * min(positive)


def _alpha_axis(ax, positions, alphas) -> None:
    """An x axis of one category per alpha."""
    ax.set_xticks(positions, [f"{a:g}" for a in alphas])
    ax.set_xlabel("α")


def _per_alpha_panel(ax, positions, alphas, ylabel: str, title: str, grid: str = "y") -> None:
    """Finish a panel of one category per alpha: its axes, title, grid and legend."""
    _alpha_axis(ax, positions, alphas)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis=grid)
    ax.legend(fontsize="small")


def _colours(alphas) -> dict[float, tuple]:
    cmap = plt.get_cmap("viridis")
    count = max(len(alphas) - 1, 1)
    return {alpha: cmap(0.9 * i / count) for i, alpha in enumerate(alphas)}


# Where _save puts a figure's PNG: None writes the file; a dict keeps the bytes by path
# instead (a figure worker process, which draws and leaves the writing to the study's
# process, the only one that may write into its claimed results folder).
_rendered: dict[Path, bytes] | None = None


def _save(figure, path: Path, title: str | None = None) -> None:
    """Lay out and write (or keep, see `_rendered`) the figure, under `title` if given."""
    if title is not None:
        figure.suptitle(title, fontsize="medium")
    for text in figure.texts + [ax.title for ax in figure.axes]:
        text.set_text(_literal(text.get_text()))  # free text: a `$` is a dollar sign
    # laid out at the resolution it is saved at: the text's measurements, which are most
    # of tight_layout's time, are then cached for the drawing (10 % of a figure's time)
    figure.set_dpi(DPI)
    figure.tight_layout()
    # tight_layout leaves a placeholder layout engine behind, for which savefig draws
    # the whole figure once more before drawing it (a third of a figure's time); the
    # layout is done, so the figure gets none
    figure.set_layout_engine(None)
    if _rendered is not None:
        buffer = io.BytesIO()
        figure.savefig(buffer, dpi=DPI, format="png")
        _rendered[Path(path)] = buffer.getvalue()
    else:
        write_atomic(path, lambda p: figure.savefig(p, dpi=DPI, format="png"))
    plt.close(figure)


def rendered(draw: Callable, *args) -> tuple[object, dict[Path, bytes]]:
    """`draw(*args)` (a plot_ function) with its figures kept as PNG bytes by path, not
    written: (what it returned, {path: bytes})."""
    global _rendered
    _rendered = {}
    try:
        return draw(*args), _rendered
    finally:
        _rendered = None


def _by_alpha(trajectory: pd.DataFrame):
    for alpha, frame in trajectory.groupby("alpha", sort=True):
        yield float(alpha), frame


def _draw_states(ax, trajectory, states, colours):
    """Path in the plane for two states (as the paper's Zermelo figure), else x(t)."""
    if len(states) == 2:
        for alpha, frame in _by_alpha(trajectory):
            ax.plot(frame[states[0]], frame[states[1]], color=colours[alpha],
                    label=_alpha_label(alpha))
        ax.set_xlabel(states[0])
        ax.set_ylabel(states[1])
        ax.set_title("Optimal trajectories")
    else:
        _draw_against_time(ax, trajectory, states, colours)
        ax.set_ylabel(", ".join(states) if len(states) < 4 else "states")
        ax.set_title("Optimal state trajectories")


def _draw_against_time(ax, trajectory, columns, colours):
    """Each column against t, one colour per alpha, one line style per column."""
    for alpha, frame in _by_alpha(trajectory):
        for index, column in enumerate(columns):
            ax.plot(frame["t"], frame[column], color=colours[alpha],
                    linestyle=["-", "--", ":", "-."][index % 4],
                    label=_alpha_label(alpha) if index == 0 else None)
    ax.set_xlabel("t")


def _draw_mu2(ax, trajectory, parameters, colours):
    costate = all(f"mu_{q}" in trajectory for q in parameters)
    peaks = []
    for alpha, frame in _by_alpha(trajectory):
        total = sum(frame[f"mu_{q}"] ** 2 for q in parameters) if costate else frame["penalty"]
        ax.plot(frame["t"], total, color=colours[alpha], label=_alpha_label(alpha))
        peaks.append(float(np.nanmax(np.abs(total))) if len(total) else 0.0)
    if _spans_decades(peaks):
        positive = [peak for peak in peaks if peak > 0]
        ax.set_yscale("log")  # mu(tf) = 0: the axis ends four decades below the least peak
        ax.set_ylim(min(positive) * 1e-4, max(positive) * 3)
    ax.set_xlabel("t")
    if costate:
        label = " + ".join(f"μ_{q}²" for q in parameters) if len(parameters) < 4 else "Σ μ_q²"
        ax.set_ylabel(f"{label}(t)")
        ax.set_title("Sensitivity of the cost-to-go, μ²(t)")
    else:
        ax.set_ylabel("penalty integrand (before α)")
        ax.set_title("Weighted sensitivity along the path")


def _draw_controls(ax, trajectory, controls, colours):
    _draw_against_time(ax, trajectory, controls, colours)
    ax.set_ylabel(", ".join(controls))
    ax.set_title("Optimal control u*(t)")


def _draw_spread(ax, samples, colours):
    alphas = sorted(colours)
    finite = samples[np.isfinite(samples["J"])]  # failed draws are counted in the summary
    data = [finite.loc[finite["alpha"] == a, "J"].to_numpy() for a in alphas]
    positions = np.arange(len(alphas))
    parts = ax.boxplot(data, positions=positions, widths=0.6, patch_artist=True,
                       showfliers=False)
    for patch, alpha in zip(parts["boxes"], alphas):
        patch.set_facecolor(colours[alpha])
        patch.set_alpha(0.5)
    rng = np.random.default_rng(20261212)  # jitter only, apart from any draw seed
    for position, alpha, costs in zip(positions, alphas, data):
        jitter = rng.uniform(-0.15, 0.15, costs.size)
        ax.scatter(position + jitter, costs, s=6, color=colours[alpha],
                   label=_alpha_label(alpha))
    if "status" in samples:  # censored draws (free time): marked above their alpha
        for position, alpha in zip(positions, alphas):
            count = int(((samples["alpha"] == alpha) & (samples["status"] == "no_stop")).sum())
            if count:
                ax.annotate(f"{count} never\nstopped", (position, 1.0),
                            xycoords=("data", "axes fraction"), ha="center", va="top",
                            fontsize="x-small", color="firebrick")
    _alpha_axis(ax, positions, alphas)
    ax.set_ylabel("J on the perturbed models")
    ax.set_title("Monte-Carlo spread of the cost")


def _draw_spread_scale(ax, samples, colours):
    """The standard deviation of J per alpha on a log scale: spreads that span decades,
    flat boxes on the linear panel, stay readable."""
    alphas = sorted(colours)
    finite = samples[np.isfinite(samples["J"])]
    spreads = [float(np.std(finite.loc[finite["alpha"] == a, "J"], ddof=1))
               if (finite["alpha"] == a).sum() > 1 else np.nan for a in alphas]
    positions = np.arange(len(alphas))
    ax.bar(positions, spreads, color=[colours[a] for a in alphas], width=0.6)
    if any(np.isfinite(v) and v > 0 for v in spreads):
        ax.set_yscale("log")
    _alpha_axis(ax, positions, alphas)
    ax.set_ylabel("standard deviation of J")
    ax.set_title("Spread per α (log scale)")
    ax.grid(alpha=0.3, axis="y")


def _legend(ax):
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize="small", title="weight", title_fontsize="small")


def _mark_joins(ax, joins) -> None:
    """The phase joins as dotted vertical lines on a plot against t."""
    if ax.get_xlabel() == "t":
        _draw_joins(ax, joins)


def _draw_joins(ax, joins) -> None:
    for index, join in enumerate(joins or ()):
        ax.axvline(join, color="0.45", linestyle=":", linewidth=1.0,
                   label="phase join" if index == 0 else None)


def plot_study(where: Callable[[str], Path], title: str, states, controls, parameters,
               trajectory: pd.DataFrame, samples: pd.DataFrame | None = None,
               summary: pd.DataFrame | None = None, joins=None) -> list[Path]:
    """Write the study's figures to `where(name)` for each file name; returns their paths.
    `joins`: the times where phases meet, marked on every plot against t."""
    written: list[Path] = []
    if trajectory.empty:
        return written
    colours = _colours(sorted(trajectory["alpha"].unique()))

    def single(name, draw, *args):
        figure, ax = plt.subplots(figsize=(6.4, 4.4))
        draw(ax, *args)
        _mark_joins(ax, joins)
        ax.grid(alpha=0.3)
        _legend(ax)
        _save(figure, where(name), title)
        written.append(where(name))

    single("trajectories.png", _draw_states, trajectory, states, colours)
    single("mu2.png", _draw_mu2, trajectory, parameters, colours)
    single("controls.png", _draw_controls, trajectory, controls, colours)
    if samples is not None and not samples.empty:
        figure, (ax, right) = plt.subplots(1, 2, figsize=(11, 4.4),
                                           gridspec_kw={"width_ratios": [3, 2]})
        _draw_spread(ax, samples, colours)
        ax.grid(alpha=0.3)
        _legend(ax)
        _draw_spread_scale(right, samples, colours)
        _save(figure, where("montecarlo.png"), title)
        written.append(where("montecarlo.png"))

    figure, axes = plt.subplots(2, 2, figsize=(11, 8))
    _draw_states(axes[0, 0], trajectory, states, colours)
    _draw_mu2(axes[0, 1], trajectory, parameters, colours)
    if samples is not None and not samples.empty:
        _draw_spread(axes[1, 0], samples, colours)
    else:
        axes[1, 0].set_axis_off()
    _draw_controls(axes[1, 1], trajectory, controls, colours)
    for ax in axes.flat:
        _mark_joins(ax, joins)
        ax.grid(alpha=0.3)
    _legend(axes[0, 0])
    figure.suptitle(f"{title}: results for different levels of desensitization")
    _save(figure, where("summary.png"))
    written.append(where("summary.png"))

    if summary is not None and summary["J_std"].notna().any():
        written += _plot_cost(where, title, summary, colours)
    return written


def _plot_cost(where: Callable[[str], Path], title: str, summary: pd.DataFrame,
               colours) -> list[Path]:
    summary = summary[summary["J_std"].notna()].sort_values("alpha")
    alphas = summary["alpha"].to_list()
    positions = np.arange(len(alphas))

    figure, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.bar(positions, summary["J_nominal"], width=0.5, color="0.75",
           label="nominal cost (p = p0)")
    # Clipped at 0: when every draw gives the same J, the mean can round past min or max.
    below = (summary["J_mean"] - summary["J_min"]).clip(lower=0.0)
    above = (summary["J_max"] - summary["J_mean"]).clip(lower=0.0)
    for i, (position, alpha, mean, low, high) in enumerate(zip(positions, alphas,
                                                               summary["J_mean"], below,
                                                               above)):
        ax.errorbar(position, mean, yerr=[[low], [high]], fmt="o", capsize=6,
                    color=colours.get(alpha, "k"),
                    label="Monte-Carlo mean, min-max (colour: α)" if i == 0 else None)
    _per_alpha_panel(ax, positions, alphas, "cost J",
                     "Cost per α: Monte-Carlo min-max, nominal in grey")
    _save(figure, where("cost.png"), title)

    figure, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(summary["J_std"], summary["J_nominal"], "-", color="0.6", zorder=1)
    for alpha, std, cost in zip(alphas, summary["J_std"], summary["J_nominal"]):
        ax.scatter(std, cost, color=colours.get(alpha, "k"), zorder=2,
                   label=_alpha_label(alpha))
    ax.set_xlabel("Monte-Carlo standard deviation of J")
    ax.set_ylabel("nominal cost J (p = p0)")
    ax.set_title("Trade-off: nominal cost against dispersion")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    _save(figure, where("tradeoff.png"), title)
    return [where("cost.png"), where("tradeoff.png")]


def plot_compare(path: Path, title: str, frame: pd.DataFrame) -> Path:
    """Each method's trade-off curve: nominal cost against Monte-Carlo spread of J."""
    figure, ax = plt.subplots(figsize=(7, 4.8))
    markers = dict(zip(frame["method"].unique(), "os^Dv<>p*h"))
    for method, group in frame.groupby("method", sort=False):
        group = group[group["J_std"].notna()].sort_values("alpha")
        ax.plot(group["J_std"], group["J"], marker=markers.get(method, "o"), label=method)
        for _, row in group.iterrows():
            ax.annotate(f"{row['alpha']:g}", (row["J_std"], row["J"]), fontsize="x-small",
                        textcoords="offset points", xytext=(4, 3))
    ax.set_xlabel("Monte-Carlo standard deviation of J")
    ax.set_ylabel("nominal cost J (p = p0)")
    ax.set_title("Trade-off per method (points labelled with α)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", title="method", title_fontsize="small")
    _save(figure, path, title)
    return path


def plot_frontier(path: Path, title: str, frontier: pd.DataFrame, sweep: pd.DataFrame,
                  bound: str) -> Path:
    """The frontier of Problem 1 (or 2) with the alpha-sweep points on it."""
    figure, ax = plt.subplots(figsize=(7, 4.8))
    solved = frontier[frontier["status"] == "solved"].sort_values("J_c")
    problem = "Problem 1: min J s.t. J_c ≤ D" if bound == "sensitivity" else \
        "Problem 2: min J_c s.t. J ≤ J̄"
    ax.plot(solved["J_c"], solved["J"], "-", color="0.3", marker=".", label=problem)
    points = sweep[sweep["status"] == "solved"]
    colours = _colours(sorted(points["alpha"]))
    for _, row in points.iterrows():
        ax.scatter(row["sensitivity"], row["J"], color=colours[row["alpha"]], zorder=3,
                   label=f"alpha sweep, {_alpha_label(row['alpha'])}")
    ax.set_xscale("log")
    ax.set_xlabel("sensitivity cost J_c (the sweep's sensitivity column)")
    ax.set_ylabel("cost J")
    ax.set_title("Cost-desensitization frontier and the α sweep")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="x-small")
    _save(figure, path, title)
    return path


def _small_multiples(rows: int, alphas: int):
    """(figure, axes (rows, columns)): a row per quantity, a column per alpha, sharing t
    down a column and the quantity's axis along a row."""
    columns = max(1, alphas)
    return plt.subplots(rows, columns, figsize=(2.2 + 2.4 * columns, 1.2 + 2.2 * rows),
                        squeeze=False, sharex="col", sharey="row")


def _label_panel(ax, row: int, column: int, rows: int, alpha: float, ylabel: str,
                 size: str | None = None) -> None:
    """A small multiple's grid and labels: alpha over the top row, t under the bottom one,
    the quantity beside the first column."""
    ax.grid(alpha=0.3)
    if row == 0:
        ax.set_title(_alpha_label(alpha), fontsize="medium")
    if row == rows - 1:
        ax.set_xlabel("t")
    if column == 0:
        ax.set_ylabel(ylabel, **({"fontsize": size} if size else {}))


def plot_montecarlo_trajectories(path: Path, title: str, states, paths: dict,
                                 nominal: pd.DataFrame) -> Path:
    """State trajectories of some Monte-Carlo draws (as the paper's LQR figures): a row
    per state, a column per alpha (small multiples: alphas whose paths overlap stay
    readable), thin lines for the draws, the nominal solution dashed in black."""
    shown = list(states)[:4]
    alphas = sorted(paths)
    figure, axes = _small_multiples(len(shown), len(alphas))
    colours = _colours(alphas)
    for row, state in enumerate(shown):
        for column, alpha in enumerate(alphas):
            ax = axes[row, column]
            t, x = paths[alpha][0], paths[alpha][1][row]  # each alpha on its own grid
            for j in range(x.shape[0]):
                ax.plot(t, x[j], color=colours[alpha], alpha=0.35, linewidth=0.8,
                        label="draws" if j == 0 and row == 0 and column == 0 else None)
            frame = nominal[nominal["alpha"] == alpha]
            ax.plot(frame["t"], frame[state], color="k", linewidth=0.9, linestyle="--",
                    label="nominal (p = p0)" if row == 0 and column == 0 else None)
            _label_panel(ax, row, column, len(shown), alpha, state)
    axes[0, 0].legend(fontsize="x-small")
    title = _fitted(title, figure)
    figure.suptitle(f"{title}\nMonte-Carlo simulations: the open-loop control of each α on "
                    "perturbed models", fontsize="medium")
    _save(figure, path)
    return path


def plot_limits(path: Path, title: str, panels: dict) -> Path:
    """Each path constraint (a row, at most four) per alpha (a column): g = lhs - rhs
    along the draws' replays (thin lines), the nominal path's (dashed black), its margin
    band g +- k sigma_g where a margin was solved (shaded), and the limit (red)."""
    shown = list(panels.items())[:4]
    alphas = sorted({alpha for _, panel in shown for alpha in panel["alphas"]})
    figure, axes = _small_multiples(len(shown), len(alphas))
    colours = _colours(alphas)
    for row, (name, panel) in enumerate(shown):
        k = panel["margin"]
        for column, alpha in enumerate(alphas):
            ax = axes[row, column]
            one = panel["alphas"].get(alpha)
            first = row == 0 and column == 0
            if one is not None:
                for j, g in enumerate(one["draws"]):
                    ax.plot(one["t"], g, color=colours[alpha], alpha=0.35, linewidth=0.8,
                            label="draws" if j == 0 and first else None)
                ax.plot(one["t_nominal"], one["nominal"], color="k", linewidth=0.9,
                        linestyle="--", label="nominal (p = p0)" if first else None)
                if one["sigma"] is not None and k > 0:
                    ax.fill_between(one["t_nominal"], one["nominal"] - k * one["sigma"],
                                    one["nominal"] + k * one["sigma"], color="0.6",
                                    alpha=0.35, linewidth=0,
                                    label=f"nominal ± {k:g} σ (margin)" if first else None)
            for bound in (panel["upper"], panel["lower"]):
                if np.isfinite(bound):
                    ax.axhline(bound, color="tab:red", linewidth=1.0,
                               label="limit" if first and bound == panel["upper"] or
                               first and not np.isfinite(panel["upper"]) else None)
            margin = f", margin {k:g} σ" if k > 0 else ""
            _label_panel(ax, row, column, len(shown), alpha,
                         f"{_literal(panel['label'])}\n({name}{margin}): lhs − rhs", "small")
    axes[0, 0].legend(fontsize="x-small")
    figure.suptitle(f"{_fitted(title, figure)}\nPath limits on perturbed flights (open loop)",
                    fontsize="medium")
    _save(figure, path)
    return path


def plot_closed_loop(where: Callable[[str], Path], title: str, open_summary, closed_summary,
                     gains: pd.DataFrame, joins=None) -> list[Path]:
    """closedloop.png (the spread of J per alpha, open and closed loop on the same draws),
    effort.png (the feedback's mean effort and tracking cost against alpha) and gains.png
    (every gain K_<control>_<state> over time, per alpha; `joins`, the phase joins,
    marked)."""
    closed = closed_summary[closed_summary["J_std"].notna()].sort_values("alpha")
    alphas = closed["alpha"].to_list()
    colours = _colours(alphas)
    positions = np.arange(len(alphas))
    written = []

    figure, ax = plt.subplots(figsize=(6.4, 4.4))
    width = 0.38
    if open_summary is not None and "J_std" in open_summary:
        opened = open_summary.set_index("alpha")["J_std"].reindex(alphas)
        ax.bar(positions - width / 2, opened, width, color="0.7", label="open loop")
    ax.bar(positions + width / 2, closed["J_std"], width,
           color=[colours[alpha] for alpha in alphas], label="closed loop (colour: α)")
    if _spans_decades(closed["J_std"]):
        ax.set_yscale("log")
    _per_alpha_panel(ax, positions, alphas, "standard deviation of J over the draws",
                     "Spread of the cost: open against closed loop (same draws)")
    _save(figure, where("closedloop.png"), title)
    written.append(where("closedloop.png"))

    figure, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(positions, closed["effort_mean"], "-", color="0.6", zorder=1)
    ax.scatter(positions, closed["effort_mean"], color=[colours[alpha] for alpha in alphas],
               zorder=2, label="feedback effort (colour: α)")
    ax.plot(positions, closed["track_mean"], "s--", color="0.3", label="tracking cost")
    if _spans_decades([*closed["effort_mean"], *closed["track_mean"]]):
        ax.set_yscale("log")
    _per_alpha_panel(ax, positions, alphas, "mean over the draws",
                     "Feedback effort ∫ |u - u*|² dt and tracking cost per α", grid="both")
    _save(figure, where("effort.png"), title)
    written.append(where("effort.png"))

    names = [c for c in gains.columns if c.startswith("K_")]
    if names and len(gains):
        figure, axes = plt.subplots(len(names), 1, figsize=(7, 2.2 + 1.8 * len(names)),
                                    sharex=True, squeeze=False)
        for ax, name in zip(axes[:, 0], names):
            for alpha, frame in gains.groupby("alpha", sort=True):
                ax.plot(frame["t"], frame[name], color=colours.get(float(alpha), "k"),
                        label=_alpha_label(float(alpha)))
            ax.set_ylabel(name)
            ax.grid(alpha=0.3)
            _draw_joins(ax, joins)
        axes[0, 0].set_title("TV-LQR gains K(t) = R⁻¹ B(t)ᵀ P(t) per α")
        axes[0, 0].legend(fontsize="small")
        axes[-1, 0].set_xlabel("t")
        _save(figure, where("gains.png"), title)
        written.append(where("gains.png"))
    return written
