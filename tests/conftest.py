"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

from hzd_mj.hzd import gait as gait_mod
from hzd_mj.hzd import optimize, zero_dynamics
from hzd_mj.model.params import BipedParams
from hzd_mj.product.figures import plots
from hzd_mj.product.input.gait_file import SEED_F


@pytest.fixture(scope="session")
def opt():
    """The optimized example gait from the seed's vector f: (gait, zero dynamics, q+, dq+)."""
    p = BipedParams()
    g0, d = gait_mod.from_seed_f(np.array(SEED_F), p)
    res = optimize.optimize_gait(g0, d, p)
    zd = zero_dynamics.analyze(res.gait, p)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    return res.gait, zd, orb.q[0], orb.dq[0]


@pytest.fixture
def captured(monkeypatch):
    """The figures a plot function makes, drawn and kept open instead of saved."""
    figs = []

    def keep(fig, path, tight_box=False):
        fig.canvas.draw()
        figs.append(fig)
        return path

    monkeypatch.setattr(plots, "save_figure", keep)
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A working folder for one case: the current folder, HOME and the crash folder inside it."""
    work = tmp_path / "work"
    work.mkdir()
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("HZD_MJ_CRASH_DIR", str(tmp_path))
    return work
