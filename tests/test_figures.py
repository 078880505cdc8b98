"""What the figures say about themselves: K per skill and pooled in fig. 2's panels, the
release marker and its legend only where the hand released the tip, the demonstrations
drawn above the tip's path."""

import numpy as np
import pytest

from drake_flowfield import FlowField, demonstrations_to_xy, load_letter
from drake_flowfield.experiments import figures


@pytest.fixture
def captured(monkeypatch):
    """The figures the plotting functions would save, kept open."""
    saved = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: saved.append(fig) or path)
    yield saved
    for fig in saved:
        figures.plt.close(fig)


def test_fig2_panels_give_k_per_letter_and_pooled(captured, tmp_path):
    a, b = load_letter("A"), load_letter("B")
    fa = FlowField(3, weighting="gated").fit(*demonstrations_to_xy(a.demos[:3], dt=a.dt))
    fb = FlowField(4, weighting="gated").fit(*demonstrations_to_xy(b.demos[:3], dt=b.dt))
    both = FlowField.union([fa, fb], names=["A", "B"])
    assert figures.components_label(both) == "K = 3 (A) + 4 (B) = 7 pooled"
    assert figures.components_label(fa) == "K = 3"
    figures.plot_fields_2d({"gated": both}, a.demos[:3], tmp_path / "f.png", grid=20,
                           rollout_steps=5)
    titles = [ax.get_title() for ax in captured[0].axes]
    assert "gated weights, K = 3 (A) + 4 (B) = 7 pooled" in titles


def _path_and_demos():
    t = np.linspace(0, 1, 50)
    p = np.column_stack([0.8 + 0 * t, 0.1 * t, 0.4 + 0.1 * t])
    return {"gated": p}, {"A": [p + 0.001, p - 0.001]}


@pytest.mark.parametrize("releases, marked", [(None, False), ({"gated": []}, False),
                                              ({"gated": [np.array([0.8, 0.05, 0.45])]}, True)])
def test_fig4_names_the_release_only_where_there_is_one(captured, tmp_path, releases, marked):
    runs, demos = _path_and_demos()
    figures.plot_tip_paths(runs, demos, tmp_path / "f.png", release_points=releases)
    fig = captured[0]
    assert ("where the hand released" in fig._suptitle.get_text()) == marked
    crosses = [line for ax in fig.axes for line in ax.get_lines() if line.get_marker() == "x"]
    assert bool(crosses) == marked


def test_fig4_draws_the_demonstrations_above_the_path(captured, tmp_path):
    runs, demos = _path_and_demos()
    figures.plot_tip_paths(runs, demos, tmp_path / "f.png")
    ax = captured[0].axes[0]
    grey = [line for line in ax.get_lines() if line.get_color() == "0.55"]
    path = [line for line in ax.get_lines() if line.get_color() == figures.SCHEME_COLORS["gated"]
            and line.get_marker() in ("None", "", None)]
    assert grey and path
    assert min(g.get_zorder() for g in grey) > max(p.get_zorder() for p in path)
    assert all((p.get_alpha() or 1.0) < 1.0 for p in path)
