"""The figures: analogues of the paper's Fig. 2 to 5 (matplotlib, PNG).

Every function takes plain arrays (the logs of a run, as written to the run
``.npz`` files) and a path, writes one PNG and returns the path. No Drake.
Positions in the world frame are shown in centimetres: the front view looks
at the board from the robot's side (horizontal axis = world -y, the letter's
right; vertical = world z), the top view shows depth (world x) against -y.

The matplotlib backend is the caller's: this module selects none (the command
line draws with a non-interactive one).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Ellipse

__all__ = ["components_label", "plot_fields_2d", "plot_skills", "plot_tip_paths",
           "plot_tracking", "skill_colors", "SCHEME_COLORS"]

SCHEME_COLORS = {"independent": "tab:blue", "gmm": "tab:red", "gated": "tab:green"}


def _save(fig, path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _ellipse(ax, mean, cov, color, n_std=2.0, **kw):
    vals, vecs = np.linalg.eigh(cov)
    vals = np.maximum(vals, 1e-18)
    angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
    ax.add_patch(Ellipse(mean, 2 * n_std * np.sqrt(vals[1]), 2 * n_std * np.sqrt(vals[0]),
                         angle=angle, facecolor=color, edgecolor=color, alpha=0.25, **kw))


def plot_fields_2d(fields: dict, demos: list, path, *, grid: int = 140, rollout_steps=300,
                   dt=0.01, unit: str = "source units, about cm", title: str = ""):
    """Fig. 2: 2-D fields, one panel per scheme, colour = sum of the weights, arrows = velocity.

    Parameters
    ----------
    fields : dict of str -> FlowField
        Fitted 2-D fields (e.g. ``{"independent": ..., "gmm": ..., "gated": ...}``),
        all learned from the same demonstrations.
    demos : list of ndarray, each shape (T_i, 2)
        The demonstrations (drawn in grey; rollouts from their first points
        in black), in ``unit``.
    unit : str
        The positions' unit, for the axis labels.
    """
    allx = np.vstack(demos)
    lo, hi = allx.min(0), allx.max(0)
    pad = 0.35 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
    P = np.column_stack([gx.ravel(), gy.ravel()])
    qx, qy = np.meshgrid(np.linspace(lo[0], hi[0], 26), np.linspace(lo[1], hi[1], 20))
    Q = np.column_stack([qx.ravel(), qy.ravel()])
    n = len(fields)
    aspect = (hi[1] - lo[1]) / (hi[0] - lo[0])
    fig, axes = plt.subplots(n, 1, figsize=(9, 9 * aspect * n + 1.2), squeeze=False)
    spacing = (hi[0] - lo[0]) / 26
    mesh = None
    peak = 0.0
    for ax, (name, field) in zip(axes[:, 0], fields.items()):
        total = field.weights(P).sum(axis=1)
        peak = max(peak, float(total.max()))
        amp = np.clip(total, 0, 1).reshape(gx.shape)
        mesh = ax.pcolormesh(gx, gy, amp, cmap="Blues", vmin=0, vmax=1, shading="auto")
        V = field.velocity(Q)
        speed = np.linalg.norm(V, axis=1)
        cap = np.percentile(np.linalg.norm(field.velocity(allx), axis=1), 95)
        length = 0.9 * spacing * np.minimum(speed / cap, 1.0)
        U = V / np.maximum(speed, 1e-12)[:, None] * length[:, None]
        moving = speed > 1e-3 * cap
        ax.quiver(Q[moving, 0], Q[moving, 1], U[moving, 0], U[moving, 1], color="tab:orange",
                  angles="xy", scale_units="xy", scale=1, width=0.0025)
        for d in demos:
            ax.plot(d[:, 0], d[:, 1], color="0.45", lw=0.6)
        for d in demos[:: max(1, len(demos) // 4)]:
            r = field.rollout(d[0], dt, rollout_steps)
            ax.plot(r[:, 0], r[:, 1], color="k", lw=1.4)
            ax.plot(*d[0], "o", color="k", ms=3)
        ax.set_title(f"{name} weights, {components_label(field)}", fontsize=10,
                     color=SCHEME_COLORS.get(name, "k"))
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xlabel(f"x [{unit}]")
        ax.set_ylabel(f"y [{unit}]")
    cb = fig.colorbar(mesh, ax=axes[:, 0].tolist(), shrink=0.6)
    cb.set_label("sum of the weights, shown up to 1 "
                 f"(largest on the grid: {peak:.2f})" if peak > 1 + 1e-9 else
                 "sum of the weights")
    fig.suptitle((title + "\n" if title else "") +
                 "Grey: demonstrations; black: rollouts from demonstration starts; orange "
                 "arrows: commanded velocity\n(length capped at the demonstrations' "
                 "95th-percentile speed)", fontsize=9)
    return _save(fig, path)


def components_label(field) -> str:
    """``"K = 8 (A) + 8 (B) = 16 pooled"`` for a field of several skills, ``"K = 8"`` for one."""
    skill = np.asarray(getattr(field, "component_skill_", np.zeros(field.n_components_, int)))
    names = list(getattr(field, "skill_names_", []))
    if len(names) < 2:
        return f"K = {field.n_components_}"
    parts = " + ".join(f"{int(np.sum(skill == j))} ({n})" for j, n in enumerate(names))
    return f"K = {parts} = {field.n_components_} pooled"


def _front(p):
    """Front-view coordinates [cm]: (N, 2) for (N, 3) points, (2,) for a (3,) point."""
    p = np.asarray(p)
    return np.stack([-p[..., 1], p[..., 2]], axis=-1) * 100


def _top(p):
    """Top-view coordinates [cm], shaped like :func:`_front`'s."""
    p = np.asarray(p)
    return np.stack([-p[..., 1], p[..., 0]], axis=-1) * 100


def skill_colors(field):
    """One colour per component (K,) of RGBA, shades of one colour family per skill, and one
    colour per skill name (for legends)."""
    families = ["Blues", "Oranges", "Greens", "Purples", "Reds", "Greys"]
    skill = np.asarray(field.component_skill_)
    colors, by_skill = [None] * field.n_components_, {}
    for j, name in enumerate(field.skill_names_):
        cmap = plt.get_cmap(families[j % len(families)])
        members = np.flatnonzero(skill == j)
        for i, k in enumerate(members):
            colors[k] = cmap(0.45 + 0.5 * i / max(1, len(members) - 1))
        by_skill[name] = cmap(0.7)
    return colors, by_skill


def plot_skills(field, demos_by_skill: dict, path, *, t=None, weights=None, phases=None,
                title: str = ""):
    """Fig. 3: demonstrations and Gaussians (front and top views) and the weights over time.

    Parameters
    ----------
    field : FlowField
        The union of the skills (3-D, metres); its components are coloured by
        skill (:func:`skill_colors`), with a legend.
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
        Demonstrations in the world frame [m].
    t : ndarray, shape (N,), optional
        Times of a run [s].
    weights : ndarray, shape (N, K), optional
        The weights during that run (right panel).
    phases : list of (t0, t1, label), optional
        Intervals to shade in the weights panel (e.g. the human's grasp).
    title : str
        What the figure shows (e.g. the scheme and the skills), above it.
    """
    from matplotlib.patches import Patch

    has_w = t is not None and weights is not None
    fig = plt.figure(figsize=(12 if has_w else 7, 7))
    gs = fig.add_gridspec(2, 2 if has_w else 1, width_ratios=[1, 1.3] if has_w else [1])
    ax_f, ax_t = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0])
    colors, by_skill = skill_colors(field)
    for demos in demos_by_skill.values():
        for d in demos:
            ax_f.plot(*_front(d).T, color="0.5", lw=0.6)
            ax_t.plot(*_top(d).T, color="0.5", lw=0.6)
            ax_f.plot(*_front(d[0]), "o", color="0.3", ms=3)
            ax_t.plot(*_top(d[0]), "o", color="0.3", ms=3)
    J_front = np.array([[0, -1, 0], [0, 0, 1]]) * 100
    J_top = np.array([[0, -1, 0], [1, 0, 0]]) * 100
    for k in range(field.n_components_):
        mu, S = field.means_[k], field.covariances_[k]
        _ellipse(ax_f, J_front @ mu, J_front @ S @ J_front.T, colors[k])
        _ellipse(ax_t, J_top @ mu, J_top @ S @ J_top.T, colors[k])
    skill = np.asarray(field.component_skill_)
    handles = [Patch(color=c, alpha=0.6, label=f"{name}: {int(np.sum(skill == j))} Gaussians")
               for j, (name, c) in enumerate(by_skill.items())]
    ax_f.legend(handles=handles, loc="best", fontsize=8)
    ax_f.set_title(f"front view: demonstrations and {field.n_components_} Gaussians (2 sd)")
    ax_f.set_xlabel("-y [cm]")
    ax_f.set_ylabel("z [cm]")
    ax_t.set_title("top view (board at the top)")
    ax_t.set_xlabel("-y [cm]")
    ax_t.set_ylabel("x [cm]")
    for ax in (ax_f, ax_t):
        ax.set_aspect("equal")
        ax.autoscale_view()
    if has_w:
        ax_w = fig.add_subplot(gs[:, 1])
        for k in range(weights.shape[1]):
            ax_w.plot(t, weights[:, k], color=colors[k], lw=1.0)
        for (t0, t1, label) in phases or ():
            ax_w.axvspan(t0, t1, color="0.5", alpha=0.15)
            ax_w.text(0.5 * (t0 + t1), 1.04, label, ha="center", fontsize=8)
        ax_w.set_ylim(0, 1.1)
        ax_w.set_xlabel("time [s]")
        ax_w.set_ylabel("weight h_k")
        ax_w.legend(handles=handles, loc="upper right", fontsize=8)
        ax_w.set_title("weights during the run (colours match the Gaussians)")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_tip_paths(runs: dict, demos_by_skill: dict, path, *, release_points=None,
                   title: str = ""):
    """Fig. 4: tip paths of the same script under different weighting schemes.

    Parameters
    ----------
    runs : dict of str -> ndarray, shape (N, 3)
        Tip positions p_WT [m] per scheme.
    demos_by_skill : dict of str -> list of ndarray (T_i, 3)
    release_points : dict of str -> list of ndarray (3,), optional
        Where the hand released the tip, per scheme (drawn as crosses; the legend names
        the crosses only where there is one). The demonstrations are drawn above the
        paths, which are translucent, so that neither hides the other.
    title : str
        What the figure shows (e.g. the scenario and the skills), above it.
    """
    n = len(runs)
    fig, axes = plt.subplots(2, n, figsize=(4.8 * n, 7.5), squeeze=False)
    for j, (scheme, p) in enumerate(runs.items()):
        color = SCHEME_COLORS.get(scheme, "k")
        for view, ax in ((_front, axes[0, j]), (_top, axes[1, j])):
            for demos in demos_by_skill.values():
                for d in demos:
                    ax.plot(*view(d).T, color="0.55", lw=0.6, zorder=3)
            ax.plot(*view(p).T, color=color, lw=1.4, alpha=0.6, zorder=2)
            ax.plot(*view(p[0]), "o", color=color, zorder=4)
            for r in (release_points or {}).get(scheme, []):
                ax.plot(*view(np.asarray(r)), "x", color="k", ms=9, mew=2, zorder=5)
            ax.set_aspect("equal")
        axes[0, j].set_title(f"{scheme} weights: front view")
        axes[1, j].set_title("top view")
        axes[0, j].set_xlabel("-y [cm]")
        axes[0, j].set_ylabel("z [cm]")
        axes[1, j].set_xlabel("-y [cm]")
        axes[1, j].set_ylabel("x [cm]")
    released = any(len(r) for r in (release_points or {}).values())
    legend = "grey: demonstrations; o: start" + (
        "; x: where the hand released the tip" if released else "")
    fig.suptitle((title + "\n" if title else "") + f"Tip paths ({legend})", fontsize=10)
    return _save(fig, path)


def plot_tracking(t, v_desired, v_actual, a_desired, a_actual, path, *, phases=None,
                  title: str = "", p_actual=None, p_desired=None, p_reference=None):
    """Fig. 5: desired against actual tip velocity and acceleration (per axis).

    With ``p_actual`` and ``p_reference`` (N, 3) [m] (a run file's ``p_WT`` and
    ``p_WT_reference``; ``p_desired`` its ``p_WT_desired``, optional) a last
    row shows how far the reference and the desired position are from the tip
    [mm]: while a push holds the tip the reference runs on along the field,
    up to its leash, and the desired position stays within its leash.

    Parameters
    ----------
    t : ndarray, shape (N,)
        [s]
    v_desired, v_actual : ndarray, shape (N, 3)
        [m/s]
    a_desired, a_actual : ndarray, shape (N, 3)
        [m/s^2]
    phases : list of (t0, t1, label), optional
        Intervals to shade (the human's grasps).
    title : str
        What the figure shows (e.g. the scheme and the skills), above it.
    """
    with_reference = p_actual is not None and p_reference is not None
    fig = plt.figure(figsize=(12, 9.5 if with_reference else 7.5))
    grid = fig.add_gridspec(4 if with_reference else 3, 2)
    first = fig.add_subplot(grid[0, 0])
    axes = np.array([[first if (i, j) == (0, 0) else fig.add_subplot(grid[i, j], sharex=first)
                      for j in range(2)] for i in range(3)])
    names = ("x", "y", "z")
    for i in range(3):
        for j, (des, act, unit) in enumerate(((v_desired, v_actual, "m/s"),
                                              (a_desired, a_actual, "m/s²"))):
            ax = axes[i, j]
            ax.plot(t, act[:, i], color="0.35", lw=1.0, label="actual")
            ax.plot(t, des[:, i], color="tab:red", lw=1.0, ls="--", label="desired")
            for t0, t1, _ in phases or ():
                ax.axvspan(t0, t1, color="tab:blue", alpha=0.12)
            ax.set_ylabel(f"{'v' if j == 0 else 'a'}_{names[i]} [{unit}]")
            if i == 0:
                ax.set_title("tip velocity" if j == 0 else "tip acceleration")
                ax.legend(loc="upper right", fontsize=8)
    if with_reference:
        for ax in axes.ravel():
            ax.tick_params(labelbottom=False)
        ax = fig.add_subplot(grid[3, :], sharex=first)
        p_actual = np.asarray(p_actual)
        ax.plot(t, 1e3 * np.linalg.norm(np.asarray(p_reference) - p_actual, axis=1),
                color="tab:green", lw=1.0, label="reference")
        if p_desired is not None:
            ax.plot(t, 1e3 * np.linalg.norm(np.asarray(p_desired) - p_actual, axis=1),
                    color="tab:red", lw=1.0, ls="--", label="desired position")
        for t0, t1, _ in phases or ():
            ax.axvspan(t0, t1, color="tab:blue", alpha=0.12)
        ax.set_ylabel("from the tip [mm]")
        ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel("time [s] (shaded: the human holds the tip)")
    else:
        for ax in axes[:2].ravel():
            ax.tick_params(labelbottom=False)
        for ax in axes[-1]:
            ax.set_xlabel("time [s] (shaded: the human holds the tip)")
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def plot_reach(demos, points, lo, hi, path, *, title: str = ""):
    """Where the arm reaches beside a skill: front (y-z) and top (y-x) views [cm].

    Parameters
    ----------
    demos : list of ndarray (T_i, 3)
        The skill's demonstrations [m], world frame.
    points : ndarray, shape (n, 3)
        The points a run checks: the start, the component means, the end [m].
    lo, hi : array, shape (3,)
        The reachable box's corners [m] (:func:`~drake_flowfield.robot.reach.reach_box`).
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, view, (i, j), label in ((axes[0], _front, (1, 2), "z [cm]"),
                                    (axes[1], _top, (1, 0), "x [cm]")):
        corner = view(lo)
        other = view(hi)
        x0, x1 = sorted([corner[0], other[0]])
        y0, y1 = sorted([corner[1], other[1]])
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=True, color="tab:green",
                                   alpha=0.12, label="reach box (pen along +x; scanned along the axes)"))
        for demo in demos:
            d = view(np.asarray(demo))
            ax.plot(d[:, 0], d[:, 1], color="0.3", lw=0.8)
        p = view(np.asarray(points))
        ax.plot(p[1:-1, 0], p[1:-1, 1], "o", ms=3, color="tab:blue", label="component means")
        ax.plot(*p[0], "^", color="tab:green", ms=8, label="start")
        ax.plot(*p[-1], "s", color="tab:red", ms=7, label="end")
        ax.set_xlabel("-y [cm]")
        ax.set_ylabel(label)
        ax.set_aspect("equal")
    axes[0].set_title("front")
    axes[1].set_title("top")
    axes[0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    return _save(fig, path)
