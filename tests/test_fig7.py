"""The paper's Fig. 7 of one walker (mjx_walk.fig7): its signals against numpy on a synthetic
trajectory, the two input forms (Frame, trajectory.npz mapping) alike, and the six panels drawn."""

from types import SimpleNamespace

import numpy as np
import pytest

from mjx_walk import fig7

PNG = b"\x89PNG\r\n\x1a\n"


def fake_frames(n=600, steps=True, dt=0.01):
    """A walking-like trajectory: a step every 0.5 s, DSP with a push in its first 0.1 s."""
    t = np.arange(n) * dt
    step = (t // 0.5).astype(int) if steps else np.zeros(n, int)
    in_step = t % 0.5
    phase = np.where(in_step < 0.12, 3, 0) if steps else np.zeros(n, int)
    f_des = np.where((phase == 3) & (in_step < 0.1), 60.0 + step, 0.0)
    col = lambda a: np.asarray(a)[:, None]  # (n_frames, n_recorded=1)
    out = SimpleNamespace(f_des=col(f_des), f_push_actual=col(f_des * 0.9 + 2),
                          push_dir_err=col(np.where(f_des > 0, 0.1, 0.0)))
    stance = step % 2
    foot = np.zeros((n, 1, 2, 3))
    foot[np.arange(n), 0, stance, 2] = 250.0  # the leading foot carries the weight
    foot[np.arange(n), 0, 1 - stance, 2] = np.where(phase == 3, f_des * 0.9, 0.0)  # the pushing foot
    return SimpleNamespace(t=col(t), step=col(step), phase=col(phase), v_target=col(0.5 + 0 * t),
                           v_torso=col(0.5 + 0.05 * np.sin(6 * t)), v_step=col(0.48 + 0.01 * step),
                           step_length=col(0.3 + 0.001 * step), f_step=col(60.0 + step),
                           stance=col(stance), foot_force=foot, out=out)


@pytest.mark.parametrize("kind", ["walking", "no_steps", "none", "npz_mapping"])
def test_fig7_draws_all_panels_or_notes(tmp_path, kind):
    from mjx_walk import config

    cfg = config.load(None, [])
    frames = {"walking": fake_frames(), "no_steps": fake_frames(steps=False), "none": None,
              "npz_mapping": None}[kind]
    if kind == "npz_mapping":  # flat names as `mjx-walk run` saves trajectory.npz
        fr = fake_frames(n=40)
        frames = {k: getattr(fr, k) for k in ("t", "step", "phase", "v_target", "v_torso", "v_step",
                                              "step_length", "f_step", "stance", "foot_force")}
        frames.update({f"out.{k}": getattr(fr.out, k) for k in ("f_des", "f_push_actual", "push_dir_err")})
    p = fig7.figure(frames, cfg, tmp_path / "fig7.png")
    assert p.read_bytes()[:8] == PNG and p.stat().st_size > 20000


def _npz(fr):
    d = {k: getattr(fr, k) for k in ("t", "step", "phase", "v_target", "v_torso", "v_step",
                                      "step_length", "f_step", "stance", "foot_force")}
    d.update({f"out.{k}": getattr(fr.out, k) for k in ("f_des", "f_push_actual", "push_dir_err")})
    return d


def test_signals_against_numpy_and_both_input_forms():
    fr = fake_frames()
    s = fig7.signals(fr, 0)
    t = fr.t[:, 0]
    # steps every 0.5 s at dt 0.01: the first frame of step i is frame 50 i
    np.testing.assert_array_equal(s.starts, np.arange(0, 600, 50))
    np.testing.assert_array_equal(s.touchdowns, np.arange(50, 600, 50))
    in_step = t % 0.5
    np.testing.assert_array_equal(s.pushing, (in_step < 0.12) & (in_step < 0.1))
    # the trailing foot is the non-stance one; it carries 0.9 f_des in DSP
    np.testing.assert_allclose(s.trailing_grf[:, 2], np.where(in_step < 0.12, fr.out.f_des[:, 0] * 0.9, 0))
    np.testing.assert_allclose(s.dir_err_deg, np.where(fr.out.f_des[:, 0] > 0, 0.1 * 180 / np.pi, 0))
    np.testing.assert_array_equal(s.push_loaded, fr.out.f_des[:, 0] > 0)  # no push_loaded field
    np.testing.assert_allclose(s.step_target(), 0.5)
    m = fig7.signals(_npz(fr), 0)
    for f in ("t", "step", "phase", "stance", "v_step", "f_des", "f_push", "foot_force", "starts"):
        np.testing.assert_array_equal(getattr(m, f), getattr(s, f))
    one = SimpleNamespace(**{k: (np.asarray(v)[:, 0] if k != "out" else v) for k, v in vars(fr).items()})
    one.out = SimpleNamespace(**{k: v[:, 0] for k, v in vars(fr.out).items()})
    np.testing.assert_array_equal(fig7.signals(one, None).f_step, s.f_step)


def test_runs():
    assert fig7.runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 3), (4, 5)]
    assert fig7.runs(np.zeros(3, bool)) == []
