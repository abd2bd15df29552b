"""Plot helpers. Every plot function takes its data and ``ax=None`` and returns the Axes. (Frames of the robot on
its map come from :mod:`vinepaper.sim.render`.)"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from vinepaper import vocabulary
from vinepaper.io import atomic_write
from vinepaper.sim.layout import ACTION_LIMIT, REWARD_TERMS
from vinepaper.sim.render import map_image, render_frame
from vinepaper.sim.terrain import RESOLUTION, WINDOW_CENTER


# ------------------------------------------------------------------------------------------ figure files
def save_figure(fig, name: str, figures_dir, *, note: str | None = None, dpi: int = 130):
    """Save ``fig`` as ``figures_dir/name.png`` atomically (write, then rename), stamping ``note`` (the map,
    profile, seeds behind it) in its lower-left corner. Returns the path."""
    from pathlib import Path

    if note:
        fig.text(0.005, -0.01, note, fontsize=6, color="0.35", ha="left", va="top")  # below the axes
    return atomic_write(Path(figures_dir) / f"{name}.png",
                        lambda tmp: fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png"))


def _ax(ax):
    import matplotlib.pyplot as plt

    return plt.gca() if ax is None else ax


# ------------------------------------------------------------------------------------------- robot plots
def plot_saturation(params=None, *, torque_max: float = ACTION_LIMIT, ax=None):
    """Track force and forward acceleration (all four tracks equal) against motor torque (eqs. 1-3)."""
    from vinepaper.sim.robot import RobotParams, track_forces

    params = params or RobotParams()
    ax = _ax(ax)
    m = np.linspace(-torque_max, torque_max, 401)
    f = track_forces(m, params)
    ax.plot(m, params.eta_drive * m / params.r_s, ":", color="0.5", label="unsaturated (eq. 1)")
    ax.plot(m, f, lw=2, label="track force, saturated at $\\pm F_{max}$ (eq. 2)")
    ax.axhline(params.F_max, color="C3", lw=0.8, ls="--")
    ax.axhline(-params.F_max, color="C3", lw=0.8, ls="--")
    for s in (-1, 1):
        ax.axvline(s * params.saturation_torque, color="C3", lw=0.8, ls=":")
    ax.set_ylim(-2.2 * params.F_max, 2.2 * params.F_max)
    ax.set_xlabel("motor torque M [N m]")
    ax.set_ylabel("track force F [N]")
    ax.legend(loc="upper left", fontsize=8)
    return ax


def plot_series(t, series: dict, *, ylabel: str = "", ax=None, **kw):
    """Several time series ``{label: (T,)}`` against ``t`` ``(T,)``."""
    ax = _ax(ax)
    for label, y in series.items():
        ax.plot(t, y, label=label, **kw)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    if len(series) > 1:
        ax.legend(fontsize=8)
    return ax


# --------------------------------------------------------------------------------------------- map plots
def plot_map(grid, *, ax=None, extent_m: bool = False, resolution: float = RESOLUTION, **kw):
    """A passability grid (white = impassable), rows down, columns across as in the image."""
    ax = _ax(ax)
    grid = np.asarray(getattr(grid, "grid", grid))
    opts = {"cmap": "gray", "vmin": 0, "vmax": 1, "interpolation": "nearest"}
    if extent_m:
        opts["extent"] = (-0.5 * resolution, (grid.shape[1] - 0.5) * resolution,
                          (grid.shape[0] - 0.5) * resolution, -0.5 * resolution)
    ax.imshow(grid, **{**opts, **kw})
    return ax


def mark_segments(boxes: dict, *, ax=None, colors=None, lw: float = 1.5):
    """Draw labelled rectangles ``{label: (row0, col0, rows, cols)}`` (0-based cells) on a map plot."""
    from matplotlib.patches import Rectangle

    ax = _ax(ax)
    for k, (label, (r0, c0, h, w)) in enumerate(boxes.items()):
        color = (colors or {}).get(label, f"C{k}")
        ax.add_patch(Rectangle((c0 - 0.5, r0 - 0.5), w, h, fill=False, ec=color, lw=lw))
        ax.text(c0, r0 - 6, label, color=color, fontsize=9, fontweight="bold", va="bottom")
    return ax


def shade_region(mask, *, ax=None, color: str = "C1", alpha: float = 0.22, label: str | None = None):
    """Tint the cells where ``mask`` is True (e.g. the benchmark's held-out region) on a map plot."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Patch

    ax = _ax(ax)
    mask = np.asarray(mask, dtype=bool)
    rgba = np.zeros((*mask.shape, 4))
    rgba[mask] = to_rgba(color, alpha)
    ax.imshow(rgba, interpolation="nearest")
    if label:
        ax.add_artist(ax.legend(handles=[Patch(color=color, alpha=min(1.0, 2.5 * alpha), label=label)],
                                loc="upper left", fontsize=8))
    return ax


def plot_window(window: np.ndarray, *, ax=None, hitbox: bool = True):
    """A 20 x 20 local window with the robot's cell and the dashed 5 x 5 hitbox (Fig. 2b)."""
    from matplotlib.patches import Rectangle

    from vinepaper.sim.terrain import HITBOX

    ax = _ax(ax)
    ax.imshow(window, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    if hitbox:
        lo = WINDOW_CENTER - HITBOX // 2 - 0.5
        ax.add_patch(Rectangle((lo, lo), HITBOX, HITBOX, fill=False, ec="C3", ls="--", lw=1.5))
    ax.plot(WINDOW_CENTER, WINDOW_CENTER, "o", color="C3", ms=5)
    ax.set_xticks([0, 10, 19])
    ax.set_yticks([0, 10, 19])
    ax.set_xlabel("j (along y, +0.1 m per cell)")
    ax.set_ylabel("i (along x, +0.1 m per cell)")
    return ax


def plot_trajectory(states: np.ndarray, *, ax=None, resolution: float = RESOLUTION, **kw):
    """A robot trajectory ``(T, >=2)`` in metres drawn over a map plot in cell coordinates."""
    ax = _ax(ax)
    states = np.asarray(states)
    ax.plot(states[:, 1] / resolution, states[:, 0] / resolution, **kw)
    return ax


def plot_reward_terms(terms: dict, *, dt: float = 0.05, ax=None):
    """Each named reward term along an episode (``{name: (T,)}``), with ``r_speed`` drawn as subtracted."""
    ax = _ax(ax)
    t = np.arange(1, len(next(iter(terms.values()))) + 1) * dt
    for name in (*REWARD_TERMS[1:], REWARD_TERMS[0]):  # the terminal term last: its spikes on top
        if name in terms:
            y = -np.asarray(terms[name]) if name == "r_speed" else np.asarray(terms[name])
            ax.plot(t, y, label=("-" if name == "r_speed" else "") + name, lw=1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("reward per step")
    ax.legend(fontsize=8)
    return ax


def plot_counts(counts: dict, *, ax=None, order=None, color="C0"):
    """A bar chart of counts ``{label: n}`` (e.g. episode-end reasons)."""
    ax = _ax(ax)
    labels = list(order) if order else sorted(counts)
    vals = [counts.get(k, 0) for k in labels]
    ax.bar(labels, vals, color=color)
    for i, v in enumerate(vals):
        ax.text(i, v, str(v), ha="center", va="bottom", fontsize=8)
    ax.set_ylabel("episodes")
    return ax


# ------------------------------------------------------------------------------------------ results plots
class _AgentColours(Mapping):
    """The agents' figure colours, read from the one table of them (:func:`vinepaper.vocabulary.agent_colours`) when
    asked, so an agent registered after this module was imported has its colour too."""

    def __getitem__(self, name: str) -> str:
        return vocabulary.agent_colours()[name]

    def __iter__(self):
        return iter(vocabulary.agent_colours())

    def __len__(self) -> int:
        return len(vocabulary.agent_colours())


#: agent -> figure colour (agents without one take the default cycle)
AGENT_COLORS = _AgentColours()


def agent_label(algo: str) -> str:
    """The name tables and figures give ``algo`` (:func:`vinepaper.vocabulary.label`; else the name in capitals)."""
    return vocabulary.label(algo)


def plot_waypoints(waypoints_cells, *, ax=None, **kw):
    """Numbered waypoints (0-based cells) over a map plot."""
    ax = _ax(ax)
    w = np.asarray(waypoints_cells)
    ax.plot(w[:, 1], w[:, 0], "o", **{"color": "C3", "ms": 5, "mfc": "none", **kw})
    for k, (r, c) in enumerate(w, 1):
        ax.annotate(str(k), (c, r), xytext=(3, 3), textcoords="offset points", fontsize=7, color="C3")
    return ax


def plot_box_seeds(df, metric: str, *, order=None, ax=None, reference: dict | None = None, ylabel: str = ""):
    """Fig. 5: the distribution of ``metric`` over seeds per agent, a box with every seed as a point, and
    horizontal reference lines ``{label: value}`` (W-A*, straight line)."""
    import seaborn as sns

    ax = _ax(ax)
    order = list(order or dict.fromkeys(df["algo"]))
    palette = {a: AGENT_COLORS.get(a, "0.5") for a in order}
    sns.boxplot(data=df, x="algo", y=metric, hue="algo", order=order, palette=palette, ax=ax, width=0.5,
                showfliers=False, legend=False, boxprops={"alpha": 0.45})
    rng = np.random.default_rng(0)  # seaborn's stripplot jitters from an unseeded generator: same data, same figure
    for k, algo in enumerate(order):
        y = df.loc[df["algo"] == algo, metric].to_numpy(dtype=float)
        ax.scatter(k + rng.uniform(-0.12, 0.12, len(y)), y, s=25, color=palette[algo], edgecolor="k",
                   linewidth=0.5, zorder=3)
    for k, (label, value) in enumerate((reference or {}).items()):
        if value == value:
            ax.axhline(value, color=f"C{k + 3}", ls="--", lw=1, label=label)
    if reference:
        ax.legend(fontsize=7)
    ax.set_xlabel("")
    ax.set_ylabel(ylabel or metric)
    return ax


def plot_training_curves(agg, *, ax=None, xlim=None, ylim=None):
    """Fig. 6: mean training return over seeds (line) and its range (band) against % of the episode budget.

    :param agg: the second frame of :func:`vinepaper.analysis.results.training_curves`.
    """
    ax = _ax(ax)
    for algo, sub in agg.groupby("algo", sort=False):
        c = AGENT_COLORS.get(algo)
        ax.plot(sub["pct"], sub["mean"], color=c, label=agent_label(algo))
        ax.fill_between(sub["pct"], sub["lo"], sub["hi"], color=c, alpha=0.15, lw=0)
    ax.set_xlabel("% of the episode budget")
    ax.set_ylabel("mean training return")
    if xlim:
        ax.set_xlim(*xlim)
    if ylim:
        ax.set_ylim(*ylim)
    ax.legend(fontsize=8)
    return ax


def animate(grid, states, goals, path, *, every: int = 4, fps: int = 20, scale: int = 4):
    """Write a GIF of a rollout: the robot on the map with its local window and active goal, one frame per
    ``every`` control steps (from :func:`render_frame`, the env's ``rgb_array`` rendering). Atomic.

    :param states: ``(T + 1, 7)``; :param goals: ``(T + 1, 2)`` [m] the goal active at each state.
    """
    from pathlib import Path

    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    idx = list(range(0, len(states), every))
    if idx[-1] != len(states) - 1:
        idx.append(len(states) - 1)
    bg = map_image(grid, scale)
    frames = [Image.fromarray(render_frame(grid, states[i], goals[i], scale=scale, background=bg))
              .quantize(colors=64, method=Image.Quantize.FASTOCTREE) for i in idx]
    return atomic_write(path, lambda tmp: frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                                                         duration=int(1000 / fps), loop=0))


def plot_eval_success(curves, *, ax=None):
    """Training-route success rate (deterministic evaluation) against environment steps, one line per seed,
    coloured by agent. :param curves: :func:`vinepaper.analysis.results.eval_curves`."""
    ax = _ax(ax)
    for (algo, seed), sub in curves.groupby(["algo", "seed"], sort=False):
        first = seed == curves[curves["algo"] == algo]["seed"].iloc[0]
        ax.plot(sub["timesteps"] / 1e6, sub["success_rate"], "o-", ms=3, lw=1, color=AGENT_COLORS.get(algo),
                alpha=0.8, label=agent_label(algo) if first else None)
    ax.set_xlabel("environment steps [M] (all robots)")
    ax.set_ylabel("success on the training routes")
    ax.set_ylim(-0.03, 1.03)
    ax.legend(fontsize=8)
    return ax


# ------------------------------------------------------------------------------------------ the benchmark
def plot_legs_finished(table, *, kinds=("aerial", "synthetic", "test"), labels=None, target: float | None = None,
                       ax=None):
    """Bars of legs finished [%] per agent and scenario kind with their interval (notebook 07).

    :param table: rows with ``agent``, ``kind``, ``legs_finished_pct``, ``ci_low``, ``ci_high`` (one controller).
    """
    ax = _ax(ax)
    kinds = [k for k in kinds if k in set(table["kind"])]
    agents = list(dict.fromkeys(table["agent"]))
    width = 0.8 / max(len(kinds), 1)
    for j, kind in enumerate(kinds):
        r = table[table["kind"] == kind].set_index("agent").reindex(agents)
        x = np.arange(len(agents)) + (j - (len(kinds) - 1) / 2) * width
        ax.bar(x, r["legs_finished_pct"], width, label=(labels or {}).get(kind, kind), color=f"C{j}")
        ax.errorbar(x, r["legs_finished_pct"], yerr=[r["legs_finished_pct"] - r["ci_low"],
                                                     r["ci_high"] - r["legs_finished_pct"]],
                    fmt="none", ecolor="k", lw=1, capsize=2)
    if target is not None:
        ax.axhline(target, color="k", ls=":", lw=1)
    ax.set_xticks(np.arange(len(agents)), agents, rotation=15, fontsize=8)
    _percent_axis(ax, "legs finished (%)", loc="lower right", fontsize=8)
    return ax


def plot_k_sweep(controllers, *, ax=None):
    """Legs finished [%] against the hybrid's waypoint spacing k per agent, the same agent on the raw waypoints
    dashed and each agent-free controller (weighted A* + the tracker, black; + MPPI) as a line (notebook 07; rows of
    :func:`vinepaper.analysis.generalisation.controller_table`)."""
    ax = _ax(ax)
    hybrid = controllers[controllers["controller"] == "hybrid"]
    for j, (agent, g) in enumerate(hybrid.groupby("agent", sort=False)):
        ax.plot(g["k_m"], g["legs_finished_pct"], "o-", color=f"C{j}", label=f"{agent}: hybrid")
        r = controllers[(controllers["agent"] == agent) & (controllers["controller"] == "raw")]
        if len(r):
            ax.axhline(r["legs_finished_pct"].iloc[0], color=f"C{j}", ls="--", lw=0.8)
    for t in vocabulary.TERMS:  # the agent-free controllers: a line each
        row = controllers[controllers["controller"] == t.name]
        if t.family == "controller" and len(row):
            ax.axhline(row["legs_finished_pct"].iloc[0], color=t.colour or "k", lw=1.5, label=t.label)
    ax.set_xlabel("hybrid waypoint spacing k (m)")
    _percent_axis(ax, "benchmark legs finished (%)", loc="lower left", fontsize=7)
    return ax


def plot_pareto(seeds, summary, kind: str, ax=None, *, legend: bool = True):
    """Steps (x, median over finished legs) against average impassability (y) on scenarios of ``kind``: one small
    marker per seed, one large per method (its median over seeds, ringed where it is on the front), marker area
    proportional to legs finished; circles the agents raw, squares their hybrid, diamonds a path agent with its
    fallback switch, triangles the agent-free controllers (rows of :func:`vinepaper.analysis.beyond.per_seed` and
    :func:`~vinepaper.analysis.beyond.summary`)."""
    ax = _ax(ax)
    seeds, summary = seeds[seeds["kind"] == kind], summary[summary["kind"] == kind]
    for j, (_, row) in enumerate(summary.iterrows()):
        c = vocabulary.colour(row["controller"]) or vocabulary.colour(row["algo"]) or f"C{j % 10}"
        marker = {"raw": "o", "hybrid": "s", "fallback": "D"}.get(row["controller"], "^")
        mine = seeds[seeds["method"] == row["method"]]
        ax.scatter(mine["steps"], mine["avg_impass_pct"], s=0.4 * mine["legs_finished_pct"] + 2, color=c,
                   marker=marker, alpha=0.35, lw=0)
        ax.scatter([row["steps"]], [row["avg_impass_pct"]], s=2.0 * row["legs_finished_pct"] + 10, color=c,
                   marker=marker, edgecolor="k" if row["pareto"] else "none", lw=1.2, label=row["method"])
    ax.set_xlabel("control steps per finished leg (median)")
    ax.set_ylabel("average impassability on finished legs (%, median)")
    if legend:  # beside the axes: the points are what the reader looks at
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return ax


def plot_fallback_sweep(sweep):
    """Legs finished, collision steps per leg and the tracker's share of the steps against the fallback threshold
    (rows of :func:`vinepaper.analysis.beyond.fallback_sweep`): one line per path agent and seed, a star at the
    threshold the validation legs chose."""
    import matplotlib.pyplot as plt

    panels = (("legs_finished_pct", "validation legs finished (%)"),
              ("collision_steps_per_leg", "collision steps per leg"), ("tracker_pct", "steps the tracker drove (%)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 3.8))
    for (method, algo, seed), g in sweep.groupby(["method", "algo", "seed"], sort=True):
        c, m = vocabulary.colour(algo), "os^vPXd"[int(seed) % 7]  # an agent's colour, a seed's marker
        for ax, (col, _) in zip(axes, panels, strict=True):
            ax.plot(g["threshold"], g[col], "-", marker=m, ms=4, color=c, alpha=0.8,
                    label=f"{method}, seed {seed}" if ax is axes[0] else None)
            pick = g[g["chosen"].astype(bool)]
            ax.plot(pick["threshold"], pick[col], "*", ms=12, color=c, mec="k", mew=0.6)
    for ax, (_, ylabel) in zip(axes, panels, strict=True):
        ax.set_xlabel("threshold on the look-ahead impassability")
        ax.set_ylabel(ylabel)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _percent_axis(ax, ylabel: str, **legend) -> None:
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 105)
    ax.legend(**legend)


def plot_scenario_gallery(scenarios, paths=None, *, cols: int = 8, resolution: float = RESOLUTION):
    """Small maps of ``scenarios`` with their numbered waypoints and, if given, one planned path ``(n, 2)`` [m]
    per leg in ``paths[i]``; each titled with its name and leg kinds (a along, c across, o oblique, - none)."""
    import matplotlib.pyplot as plt

    rows = int(np.ceil(len(scenarios) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 2.5 * rows), squeeze=False)
    for i, (ax, s) in enumerate(zip(axes.flat, scenarios, strict=False)):
        plot_map(s.map, ax=ax)
        for path in (paths[i] if paths is not None else []):
            ax.plot(path[:, 1] / resolution, path[:, 0] / resolution, color="C2", lw=0.8)
        plot_waypoints(s.waypoints, ax=ax)
        kinds = "".join({"along": "a", "cross": "c", "oblique": "o", "any": "-"}.get(k, "?")
                        for k in getattr(s, "leg_kinds", ()))
        ax.set_title(f"{s.name} [{kinds}]", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in list(axes.flat)[len(scenarios):]:
        ax.axis("off")
    return fig
