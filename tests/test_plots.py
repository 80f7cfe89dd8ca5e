"""The run's figures say what their captions claim (issue 20, "Figures and words"): each test reads
the matplotlib artists of a figure as the plot function builds it (save_figure replaced), or the
report's document blocks, never the PNG's pixels."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from types import SimpleNamespace

import matplotlib.colors as mcolors
import numpy as np
import pytest

from hzd_mj.product.figures import plots, walk_figures
from hzd_mj.product.input.gait_file import load_spec, resolve_gait
from hzd_mj.product.report import report, captions, reader
from hzd_mj.records.metrics import Metrics

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def zd():
    from hzd_mj.hzd import zero_dynamics

    spec = load_spec(ROOT / "gaits" / "optimized_resolved.json")
    return zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model)


def _texts(fig) -> list[str]:
    """Every string a reader sees in a figure: titles, axis labels, legend entries, texts, colour-bar labels."""
    out = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel(), *(t.get_text() for t in ax.texts)]
        if ax.get_legend() is not None:
            out += [t.get_text() for t in ax.get_legend().get_texts()]
    return [s.replace("\n", " ") for s in out if s]  # a wrapped note reads as one line


def _hlines(ax) -> list:
    """The horizontal lines (axhline) of an axes: two points at one height spanning it."""
    return [ln for ln in ax.get_lines() if len(ln.get_ydata()) == 2 and ln.get_ydata()[0] == ln.get_ydata()[1]]


# ---------------------------------------------------------------------------------------------
# 1. impact_comparison.png: the closed loop has its own panel, its note covers no point


def _impacts(n=20, closed=0.138):
    rng = np.random.default_rng(0)
    return [_impact(index=k, velocity_error=0.007 + 0.001 * rng.random(), velocity_error_two_contact=0.007,
                    velocity_error_closed_loop=closed * rng.random() if k > 1 else 0.003, energy_loss_ratio=0.9968)
            for k in range(1, n + 1)]


def _impact(**fields):
    """A recorded footstrike's record (the optimized gait's first) with ``fields`` changed."""
    m = Metrics.from_dict(json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text()))
    return dataclasses.replace(m.mujoco.impacts[0], **fields)


def test_the_closed_loop_error_has_its_own_axis_without_the_tolerance(captured, tmp_path):
    impacts = _impacts()
    plots.impact_comparison(impacts, tmp_path / "i.png", tolerance=0.01)
    fig = captured[0]
    closed = 100 * np.array([i.velocity_error_closed_loop for i in impacts])
    tolerance_axes = [ax for ax in fig.axes if any(abs(ln.get_ydata()[0] - 1.0) < 1e-12 for ln in _hlines(ax))]
    closed_axes = [ax for ax in fig.axes if any(np.allclose(ln.get_ydata(), closed) for ln in ax.get_lines() if len(ln.get_ydata()) == 20)]
    assert len(tolerance_axes) == 1 and len(closed_axes) == 1
    assert tolerance_axes[0] is not closed_axes[0]  # a 13.8 % closed-loop error is not drawn against the 1 % line
    assert "no tolerance" in closed_axes[0].get_title()
    ax = tolerance_axes[0]  # the impact-map errors keep their tolerance, and both lie below it here
    assert max(np.nanmax(ln.get_ydata()) for ln in ax.get_lines() if len(ln.get_ydata()) == 20) < 1.0


def test_no_note_of_the_impact_comparison_covers_a_point(captured, tmp_path):
    plots.impact_comparison(_impacts(), tmp_path / "i.png")
    fig = captured[0]
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for text in ax.texts:
            box = text.get_window_extent(renderer)
            for other in fig.axes:
                for ln in other.get_lines():
                    if ln.get_marker() in ("None", None, ""):
                        continue
                    xy = other.transData.transform(np.column_stack([ln.get_xdata(), ln.get_ydata()]))
                    inside = (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
                    assert not np.any(inside), (text.get_text(), ln.get_label())


# ---------------------------------------------------------------------------------------------
# 2, 3. the per-step figure: Fn = 0 ticks marked and explained, steps and footstrikes counted


def _step(k, n=700, zeros=()):
    t = np.linspace(0, 0.7, n)
    force = np.column_stack([20 * np.sin(6 * t), 330 + 30 * np.cos(6 * t)])
    force[list(zeros), 1] = 0.0
    return {"index": k, "t": t, "q": np.column_stack([t, t, t]), "torque": np.column_stack([t, t]), "force": force,
            "pen": np.full(n, 1e-4), "hip": np.ones(n)}


def test_contact_dropouts_and_their_note():
    steps = [_step(1, zeros=(0, 180, 240, 480)), _step(2), _step(3, zeros=(690,)), _step(4, zeros=range(650, 700))]
    drops = walk_figures.contact_dropouts(steps)
    assert [k for k, _, _ in drops] == [1, 3, 4]  # the sample at t = 0 is the footstrike's, not the stance's
    assert [(len(e), len(o)) for _, e, o in drops] == [(3, 0), (1, 0), (0, 50)]  # single ticks: the edge; a run: off the ground
    note = walk_figures.dropout_note(drops[:2])
    assert "Fn = 0 at 4 stance ticks" in note and "step 1: 3 ticks" in note and "step 3: one tick" in note
    assert "docs/validation.md section 4" in note and "(dJ/dt) v" in note and "step 1, which starts on the analytic fixed point" in note
    assert "off the ground" not in note
    off = walk_figures.dropout_note(drops[2:])
    assert "off the ground" in off and "step 4: 50 ticks" in off and "centripetal" not in off
    assert walk_figures.dropout_note(walk_figures.contact_dropouts([_step(2)])) is None


def test_the_step_overlay_marks_the_ticks_out_of_contact(captured, tmp_path):
    steps = [_step(1, zeros=(180, 240, 480)), _step(2)]
    plots.step_overlay(steps, None, tmp_path / "s.png", "title", note="why it is zero")
    fig = captured[0]
    force_ax = fig.axes[5]
    marks = [ln for ln in force_ax.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 3 and np.all(marks[0].get_ydata() == 0)
    assert "out of contact (3 ticks)" in marks[0].get_label()
    assert "why it is zero" in fig._suptitle.get_text()


def test_the_title_counts_steps_and_footstrikes():
    ref = {"t": np.linspace(0, 0.74, 100)}
    steps = [_step(k) for k in range(1, 21)] + [{**_step(21, n=3), "t": np.array([0.0, 0.001, 0.002])}]
    title = walk_figures.steps_title(steps, [object()] * 20, ref)
    assert "steps 1-21" in title and "20 footstrikes" in title and "step 21 cut 2 ms after its footstrike" in title
    assert "all 21 steps" not in title
    whole = walk_figures.steps_title(steps[:20], [object()] * 19, ref)
    assert "steps 1-20" in whole and "19 footstrikes" in whole and "cut" not in whole


# ---------------------------------------------------------------------------------------------
# 4. zero_dynamics_limit_cycle.png


def test_the_zero_dynamics_figure_tells_its_curves_apart_and_draws_the_post_impact_level(captured, tmp_path, zd):
    plots.zero_dynamics_cycle(zd, tmp_path / "z.png")
    fig = captured[0]
    ax1, ax2 = fig.axes
    neighbours = [ln for ln in ax1.get_lines() if "one step from" in ln.get_label()]
    assert len(neighbours) == 2
    (a, b) = neighbours
    assert mcolors.to_hex(a.get_color()) != mcolors.to_hex(b.get_color()) and a.get_linestyle() != b.get_linestyle()
    legend = [t.get_text() for t in ax1.get_legend().get_texts()]
    assert all(ln.get_label() in legend for ln in neighbours)
    levels = {round(float(ln.get_ydata()[0]), 6): ln.get_label() for ln in _hlines(ax2)}
    level = round(zd.zeta_plus, 6)
    assert level in levels and "post-impact level" in levels[level] and zd.zeta_plus > zd.K
    assert round(zd.K, 6) in levels
    for scale in (0.8, 1.2):  # each neighbour's level, with whether it clears K
        start = round(zd.delta_zero**2 * zd.zeta_minus * scale**2, 6)
        assert start in levels and "K" in levels[start]
    texts = _texts(fig)
    plain = [re.sub(r"\$[^$]*\$", "", s) for s in texts]  # the words outside mathtext
    assert not any("delta_zero" in s or "dtheta" in s or "^" in s for s in plain), plain
    assert any(r"\delta_0^2" in s for s in texts) and any(r"\dot\theta" in s for s in legend)


# ---------------------------------------------------------------------------------------------
# 5. phase portraits


def _analytic_walk(zd, n, spread=0.0):
    s = np.linspace(0, 1, 150)
    q1, dq1 = zd.gait.theta(s), zd.dtheta(s)
    q = np.concatenate([np.column_stack([q1, 0 * s, 0 * s])] * n)
    dq = np.concatenate([np.column_stack([dq1 * (1 + spread * k), 0 * s, 0 * s]) for k in range(n)])
    return np.arange(len(q)) * 1e-3, q, dq, np.repeat(np.arange(1, n + 1), len(s))


def _colorbar_labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes[1:]]


def test_an_analytic_walk_that_repeats_its_step_is_one_line(captured, tmp_path, zd):
    t, q, dq, idx = _analytic_walk(zd, 10)
    plots.phase_portrait(t, q, dq, idx, zd, tmp_path / "p.png")
    fig = captured[0]
    analytic = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("analytic")]
    assert len(analytic) == 1 and "10 steps coincide" in analytic[0].get_label()
    assert len(fig.axes) == 1  # no colour bar over ten identical steps
    t, q, dq, idx = _analytic_walk(zd, 4, spread=0.01)  # steps that differ keep their colours
    plots.phase_portrait(t, q, dq, idx, zd, tmp_path / "q.png")
    assert _colorbar_labels(captured[1]) == ["analytic step"]


def test_the_mujoco_stances_are_coloured_by_their_step(captured, tmp_path, zd):
    t, q, dq, idx = _analytic_walk(zd, 10)
    s = np.linspace(0, 1, 100)
    segments = [(zd.gait.theta(s), zd.dtheta(s) * (1 + 0.01 * k), k) for k in range(1, 6)]
    plots.phase_portrait(t, q, dq, idx, zd, tmp_path / "p.png", others=[("MuJoCo", segments)])
    fig = captured[0]
    dashed = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 5 and len({mcolors.to_hex(ln.get_color()) for ln in dashed}) == 5
    assert _colorbar_labels(fig) == ["MuJoCo step"]
    assert fig.axes[1].get_ylim() == pytest.approx((1, 5))
    assert len([ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("analytic")]) == 1


# ---------------------------------------------------------------------------------------------
# 6. ground_force: the friction line is the mu it is given, the zero-force samples are marked


def test_the_ground_force_figure_draws_the_mu_it_is_given_and_marks_zero_force(captured, tmp_path):
    t = np.arange(0.0, 1.0, 1e-3)
    force = np.column_stack([20 * np.sin(6 * t), 330 + 0 * t])
    zero = np.zeros(len(t), bool)
    zero[[300, 301, 600]] = True
    force[zero, 1] = 0.0
    plots.ground_force(t, force, 1.0, tmp_path / "f.png", mu_label="the friction of the model walked", zero_force=zero,
                       note="the foot is out of contact")
    fig = captured[0]
    ax1, ax2 = fig.axes
    (mu_line,) = [ln for ln in _hlines(ax2) if ln.get_label().startswith("μ")]
    assert mu_line.get_ydata()[0] == 1.0 and "model walked" in mu_line.get_label()
    marks = [ln for ln in ax1.get_lines() if ln.get_marker() == "x"]
    assert len(marks) == 1 and len(marks[0].get_xdata()) == 3
    assert any("out of contact" in s for s in (t.get_text() for t in ax2.texts))


# ---------------------------------------------------------------------------------------------
# 7. poincare.png: the caption puts the small eigenvalues at the centre, the k = 1 rise is explained


def test_the_poincare_caption_and_the_first_step_rise(captured, tmp_path):
    caption = captions.FIGURE_CAPTIONS["poincare.png"]
    assert "on the circle" not in caption and "centre" in caption and "k = 1" in caption
    jac = np.diag([1e-4, 1e-4, 0.69, 1e-5, 1e-5])
    jac[3, 2] = 3.0  # the slow mode moves dq2 more than dq1
    eig = np.linalg.eigvals(jac)
    rising = np.array([1.0, 3.5, 2.4, 1.66])
    plots.poincare(eig, 0.69, rising, tmp_path / "p.png", jacobian=jac)
    texts = [t.get_text() for t in captured[0].axes[2].texts]
    assert len(texts) == 1 and "k = 1" in texts[0] and "dq2" in texts[0]
    plots.poincare(eig, 0.69, 0.69 ** np.arange(4), tmp_path / "q.png", jacobian=jac)
    assert not captured[1].axes[2].texts  # a distance that only falls needs no note


# ---------------------------------------------------------------------------------------------
# 8. impact_forces.png: the control ticks are drawn, the decay is fitted, the caption explains both


def _strike(k, tick_ms, tau_ms=0.5):
    t = np.arange(-0.025e-3, 3.45e-3, 25e-6)
    f = np.where(t >= 0, 3e4 * np.exp(-t / (tau_ms * 1e-3)), 0.0)
    ctrl = np.zeros((len(t), 2))
    for tick in (tick_ms, tick_ms + 1.0, tick_ms + 2.0):
        ctrl[t >= tick * 1e-3] += 1.0
    force = np.zeros((len(t), 2, 2))
    force[:, 1, 1] = f
    fine = SimpleNamespace(arrays=lambda: {"t": t, "force": force, "ctrl": ctrl})
    rec = _impact(index=k, impulse_ideal_Ns=(0.0, 14.6), impact_duration_s=3.4e-3)
    return SimpleNamespace(fine=fine, t_contact=0.0, t_pre=-25e-6, new_leg=1), rec


def test_the_footstrike_figure_marks_the_control_ticks_and_fits_the_decay(captured, tmp_path):
    pairs = [_strike(1, 0.25), _strike(2, 0.8)]
    params = SimpleNamespace(total_mass=35.0, g=9.81)
    plots.impact_forces([p[0] for p in pairs], [p[1] for p in pairs], params, tmp_path / "i.png")
    ax1 = captured[0].axes[0]
    dots = [ln for ln in ax1.get_lines() if ln.get_marker() == "."]
    ticks = np.sort(np.concatenate([ln.get_xdata() for ln in dots]))
    assert ticks == pytest.approx([0.25, 0.8, 1.25, 1.8, 2.25, 2.8], abs=0.03)
    assert "exp(-t / 0.50 ms)" in ax1.get_title()
    caption = captions.FIGURE_CAPTIONS["impact_forces.png"]
    for words in ("τ/2 = 0.5 ms", "control ticks", "kinks", "spread", "2ζ²τ"):
        assert words in caption, words


# ---------------------------------------------------------------------------------------------
# 9, 10. the report: each figure in its section; the penetration figure's title


def _run_folder(tmp_path) -> Path:
    metrics = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    metrics["mujoco"]["gait_budget"] = {"available": True, "period_gap_measured": -0.046, "converged": True,  # the five shares a budget has
                                        "contributions": {"impact_transient": -0.033, "impact_ratio": -0.0102, "stance_contact": -0.0005,
                                                          "control_sampling": -0.0026, "residual": 0.0003}}
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    import matplotlib.pyplot as plt

    for name in captions.FIGURE_CAPTIONS:  # a 2 x 2 pixel PNG in place of each figure
        plt.imsave(tmp_path / name, np.zeros((2, 2)))
    return tmp_path


def test_each_figure_is_in_the_report_section_it_belongs_to(tmp_path):
    doc = report.build(reader.load_run(_run_folder(tmp_path)))
    where, section, sub = {}, None, None
    for blk in doc.blocks:
        if blk[0] == "h" and blk[1] == 2:
            section, sub = blk[3], None
        elif blk[0] == "h" and blk[1] == 3:
            sub = blk[3]
        elif blk[0] == "figure":
            assert blk[2] not in where, f"{blk[2]} shown twice"
            where[blk[2]] = (section, sub)
    assert where[report.BUDGET_FIGURE][0] == "budget"
    for _, anchor, names in report.FIGURE_SECTIONS:
        for name in names:
            assert where[name] == ("figures", anchor), name
    assert set(where) == set(captions.FIGURE_CAPTIONS)


def test_the_penetration_figure_is_titled_for_what_it_shows(captured, tmp_path):
    steps = [{**_step(1), "label": "step 1: from the analytic fixed point, no footstrike"}, _step(2)]
    plots.penetration_and_hip(steps, None, tmp_path / "p.png")
    ax1 = captured[0].axes[0]
    assert "after each footstrike" in ax1.get_title() and "Sinking" not in ax1.get_title()
    assert [t.get_text() for t in ax1.get_legend().get_texts()] == ["step 1: from the analytic fixed point, no footstrike"]
    assert "after each footstrike" in captions.FIGURE_TITLES["penetration_and_hip.png"]
    assert "sinking" not in captions.FIGURE_CAPTIONS["penetration_and_hip.png"].lower()


# ---------------------------------------------------------------------------------------------
# The MuJoCo walk's figures end to end


@pytest.mark.slow
def test_the_mujoco_figures_of_a_walk(tmp_path, monkeypatch):
    """A 3-footstrike walk of the optimized gait with the MJCF foot's friction set to 0.8 (the
    gait's friction check is 0.6): the friction line is the model's, the analytic force ends at
    MuJoCo's last sample, the title counts 4 steps and 3 footstrikes, the stances are coloured by
    step, and step 1's ticks out of contact are marked and explained."""
    from hzd_mj.product.run import run as run_cli

    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    raw["mujoco"] = {**raw.get("mujoco", {}), "steps": 3, "friction": 0.8}
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps(raw))
    figs = {}
    save = plots.save_figure

    def keep(fig, path, tight_box=False):
        fig.canvas.draw()
        figs[Path(path).name] = (fig, _texts(fig))
        return save(fig, path, tight_box)

    monkeypatch.setattr(plots, "save_figure", keep)
    out = tmp_path / "run"
    assert run_cli.main([str(gait), "--out", str(out), "--no-video", "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["mujoco"]["effective_contact"]["friction"] == pytest.approx(0.8)
    log = np.load(out / "trajectory_mujoco.npz")

    fig, texts = figs["ground_force_mujoco.png"]
    ax1, ax2 = fig.axes
    mus = [ln.get_ydata()[0] for ln in _hlines(ax2) if ln.get_label().startswith("μ")]
    assert mus == [pytest.approx(0.8)]
    (analytic,) = [ln for ln in ax1.get_lines() if ln.get_label() == "analytic step Fn"]
    assert np.nanmax(analytic.get_xdata()) <= log["t"][-1] + 1e-12
    assert any("docs/validation.md section 4" in s for s in texts)
    assert any(ln.get_marker() == "x" for ln in ax1.get_lines())  # step 1's ticks at 0 N

    fig, texts = figs["joints_and_torques_mujoco.png"]
    title = fig._suptitle.get_text().replace("\n", " ")
    assert "steps 1-4" in title and "3 footstrikes" in title and "all 4 steps" not in title
    fig, texts = figs["phase_portrait_q1_mujoco.png"]
    assert _colorbar_labels(fig) == ["MuJoCo step"]
