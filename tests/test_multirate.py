"""Multi-rate stepping (``mujoco.coarse_timestep``): the footstrike is stepped at the fine
timestep, the stance between footstrikes at the coarse one; the batch stays bit-identical to the
serial path; the settings refuse what MuJoCo would not resolve. Its accuracy against the fixed
step is measured in sweeps/multirate.json (docs/validation.md), not asserted here: it is a
measurement, not a property."""

from __future__ import annotations

import numpy as np
import pytest

from hzd_mj.engine.mujoco import mjcf
from hzd_mj.engine.walk import walker
from hzd_mj.engine.settings import settings_from
from hzd_mj.errors import SpecError
from hzd_mj.hzd.controller import ControllerParams
from hzd_mj.model.params import BipedParams
from hzd_mj.product.input.gait_file import parse_mujoco

P = BipedParams()
GAINS = ControllerParams()


@pytest.mark.parametrize("over, field", [
    ({"coarse_timestep": 1e-3}, "at most half the contact's time constant"),
    ({"coarse_timestep": 3e-4}, "whole number of coarse timesteps"),
    ({"coarse_timestep": 1e-5}, "at least mujoco.timestep"),
    ({"coarse_timestep": 1e-4, "fine_before_s": -1.0}, "fine_before_s"),
    ({"coarse_timestep": -1e-4}, "coarse_timestep: must be a positive number"),
])
def test_settings_refuse_what_mujoco_would_not_resolve(over, field):
    with pytest.raises(SpecError, match=field):
        settings_from("validation", **over)


def test_fixed_step_records_are_unchanged_and_multirate_is_recorded():
    assert "coarse_timestep" not in settings_from("validation").as_dict()
    d = settings_from("validation", coarse_timestep=2.5e-4).as_dict()
    assert d["coarse_timestep"] == 2.5e-4 and d["fine_before_s"] == 0.003 and d["fine_after_s"] == 0.0
    s, _ = parse_mujoco({"coarse_timestep": 2.5e-4})
    assert s.coarse_timestep == 2.5e-4 and s.coarse_substeps == 4 and s.substeps == 40
    assert parse_mujoco({"coarse_timestep": None})[0].coarse_timestep is None


def _fleet(opt, settings_list, executor):
    gait, zd, q0, dq0 = opt
    models = [mjcf.build_model(P, s) for s in settings_list]
    starts = [walker.Start(tuple(q0), tuple(dq0), 2) for _ in settings_list]
    return walker.run_fleet(models, settings_list, starts, gait, GAINS, P, zd.period_s, executor, nthread=2), models


@pytest.mark.slow
def test_multirate_steps_the_footstrike_finely_and_the_stance_coarsely(opt):
    fixed = settings_from("validation")
    multi = settings_from("validation", coarse_timestep=2.5e-4)
    (rf, rm), models = _fleet(opt, [fixed, multi], "batch")
    assert rm.steps_completed == rf.steps_completed == 2 and not rm.fell
    assert rm.physics_steps < 0.3 * rf.physics_steps  # most of the walk at 10x the step
    for strike in rm.strikes:  # every logged step of every footstrike at the fine timestep
        dt = np.diff(strike.fine.arrays()["t"])
        assert np.allclose(dt, fixed.timestep, rtol=1e-6, atol=1e-12), (dt.min(), dt.max())
    assert all(m.opt.timestep == fixed.timestep for m in models)  # restored after the walk
    ticks = np.diff(rm.log["t"])
    assert np.allclose(ticks, multi.control_dt, atol=1e-9)  # the control period is the same


@pytest.mark.slow
def test_multirate_batch_is_bit_identical_to_serial(opt):
    settings = [settings_from("validation", coarse_timestep=1e-4), settings_from("validation"),
                settings_from("validation", coarse_timestep=2.5e-4, fine_before_s=0.02, fine_after_s=0.01)]
    batch, _ = _fleet(opt, settings, "batch")
    serial, _ = _fleet(opt, settings, "serial")
    for b, s in zip(batch, serial):
        assert b.physics_steps == s.physics_steps and b.simulated_s == s.simulated_s
        for key in b.log:
            assert np.array_equal(b.log[key], s.log[key]), key
        for x, y in zip(b.strikes, s.strikes):
            assert x.t_contact == y.t_contact and x.t_transient_end == y.t_transient_end
