"""Batched rollouts: one jitted segment function (a traced number of fixed-length chunks of
control ticks), MJX substeps inside a tick, one ``vmap`` over walkers. The run's length, the
recording rate, gains and scenario values are data; a program is one (batch-size bucket,
recorded-walker bucket) of one ``[robot]``/``[sim]``. Metrics accumulate online (O(walkers)
memory); a decimated trajectory is captured only for the first ``record`` walkers.

The host loop in :meth:`Engine.run` only strings 1 s segments together (for progress reports and
Ctrl-C); it never reads values inside a segment.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import math
import time
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_walk.runtime import quiet_stdout

with quiet_stdout():  # "Failed to import warp": not needed, MJX's JAX implementation is used
    from mujoco import mjx
from mjx_walk.tree import pytree

from mjx_walk import aot, hand, metrics, robot, runtime, xla_cpu
from mjx_walk.config import Config
from mjx_walk.errors import UserError
from mjx_walk.control.controller import ControlOutput, control_step
from mjx_walk.control.frames import euler_zmyx_angles
from mjx_walk.control.params import ControllerConfig, to_params
from mjx_walk.control.state import SSP_HEEL, SSP_TOE, STAND, ControllerState, initial_state
from mjx_walk.sensors import RobotIndex, Sensors, build_index, read_sensors

MAX_KNOTS = 16  # speed-profile knots per walker (padded)
SEGMENT_S = 1.0  # simulated seconds per call of the compiled segment (progress is reported between calls)
CHUNK_TICKS = 100  # ticks of the fixed-length inner scan; a run's last chunk may step past its end
DIVERGE_QVEL = 1e3  # |generalized velocity| (rad/s, m/s) past which a state counts as diverged


# Model fields a scenario.variation may change (masses, inertias, lengths, friction and the
# constants MuJoCo derives from them at qpos0); each walker carries its own copy when
# sim.variations is on.
VARIED_FIELDS = ("body_mass", "body_inertia", "body_ipos", "body_pos", "body_subtreemass",
                 "body_invweight0", "dof_invweight0", "dof_M0", "geom_friction", "geom_pos",
                 "geom_size", "geom_rbound", "geom_aabb", "actuator_acc0")


def batch_bucket(n: int) -> int:
    """The batch size a run of ``n`` walkers is padded to: the next power of two."""
    return 1 << max(0, int(n) - 1).bit_length()


class DeviceError(UserError, ValueError):
    """A device count the process cannot serve (``Engine(devices=N)``); one line, exit 2 at the CLI."""


def resolve_devices(devices: int | str | None) -> int:
    """The number of local devices a walker batch is sharded over: ``None``/1 one (today's path),
    ``"all"`` every local device, N the first N; more than ``jax.local_device_count()`` is refused."""
    if devices is None:
        return 1
    have = jax.local_device_count()
    if devices == "all":
        return have
    n = int(devices)
    if n < 1:
        raise DeviceError(f"--devices must be >= 1 or 'all', got {devices!r}")
    if n > have:
        kind = jax.default_backend()
        raise DeviceError(f"--devices {n}: this process sees {have} local {kind} device(s)"
                          + (" (on a CPU: XLA_FLAGS=--xla_force_host_platform_device_count=N, set before JAX starts)"
                             if kind == "cpu" else ""))
    return n


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during :meth:`Engine.run`; ``result`` holds the walkers' metrics up to then."""

    def __init__(self, result: "RunResult"):
        super().__init__()
        self.result = result


def enable_compilation_cache(root: str | None = None) -> str:
    """Turn on the compilation caches under one root (``mjx_walk.runtime.enable_compilation_cache``)."""
    from mjx_walk import runtime

    return runtime.enable_compilation_cache(root)


@pytree
class WalkerParams:
    """Everything that may differ between walkers (batched along axis 0; traced data)."""

    ctrl: ControllerConfig
    speed_t: jax.Array  # (MAX_KNOTS,) knot times, s
    speed_v: jax.Array  # (MAX_KNOTS,) knot speeds, m/s
    steady_start: jax.Array  # s
    push_t: jax.Array  # s (< 0: none)
    push_dur: jax.Array  # s
    push_f: jax.Array  # (3,) N, world
    hand: jax.Array  # (6,) scenario.hand: release s, fade s, ramp s, gain 1/s, lateral gain 1/s, force cap N
    init_noise: jax.Array  # rad
    start_stand: jax.Array  # 1: standing start (staggered stance, STAND phase), 0: kick start
    start_stance: jax.Array  # standing start: left foot ahead of the right, m
    init_speed: jax.Array  # kick start: m/s
    init_lateral_speed: jax.Array  # m/s toward the first stance foot (-X)
    seed: jax.Array  # uint32
    # scenario.variation (used only when sim.variations is on): the walker's own MJX model
    var_model: dict  # model field -> the walker's values (VARIED_FIELDS; {} when off)
    var_leg_length: jax.Array  # leg length scale (the start height follows it)
    var_slope: jax.Array  # ground slope along +Y, rad


@pytree
class WalkerState:
    """One walker's whole state."""

    data: mjx.Data
    ctrl: ControllerState
    acc: metrics.MetricAcc
    tick: jax.Array  # int32


@pytree
class Frame:
    """One recorded frame of a walker (decimated trajectory)."""

    t: jax.Array
    qpos: jax.Array
    qvel: jax.Array  # (nv,) generalized velocities (the energy ledger needs them)
    xpos: jax.Array  # (nbody, 3)
    xquat: jax.Array  # (nbody, 4) wxyz
    phase: jax.Array
    stance: jax.Array
    step: jax.Array
    v_target: jax.Array
    v_torso: jax.Array  # forward speed of the torso mass centre, m/s
    v_step: jax.Array  # last per-step average speed, m/s
    step_length: jax.Array
    f_step: jax.Array  # f(i), N
    push_cause: jax.Array  # why the last push ended (control.state.PUSH_CAUSES)
    leg_gap: jax.Array  # smallest leg-leg distance, m (< 0: overlap)
    heel_force: jax.Array  # (2,)
    toe_force: jax.Array  # (2,)
    foot_force: jax.Array  # (2, 3)
    cop: jax.Array  # (2, 3)
    torso_com: jax.Array  # (3,)
    ext_force: jax.Array  # (3,) external force on the torso through this tick (push, hand), N, world
    out: ControlOutput


@dataclasses.dataclass
class RunResult:
    """What a run returns on the host."""

    state: WalkerState
    frames: Frame | None  # leaves shaped (n_frames, record, ...)
    metrics: metrics.Results  # one value per walker and metric, as columns
    wall_s: float
    compile_s: float
    ticks: int

    @property
    def rows(self) -> list[dict]:
        """The metrics as one plain dict per walker (for JSON and printing)."""
        return self.metrics.rows()


def interp_speed(t, knots_t, knots_v):
    """Target speed at time t from padded knots (linear, held after the last), m/s."""
    return jnp.interp(t, knots_t, knots_v)


def _pad_knots(profile):
    pts = [tuple(map(float, k)) for k in profile]
    if len(pts) > MAX_KNOTS:
        raise ValueError(f"speed_profile has {len(pts)} knots; at most {MAX_KNOTS}")
    last = pts[-1]
    pts += [(last[0] + 1.0 + i, last[1]) for i in range(MAX_KNOTS - len(pts))]
    arr = np.array(pts, np.float32)
    return arr[:, 0], arr[:, 1]


def staggered_stance(stance, toe_pitch, r, ankle_height, toe_to_ankle, iters: int = 40):
    """Leg-line angles (lead > 0 ahead, trail < 0 behind) of a standing pose, rad.

    The leading sole is flat; the trailing foot stands on its toe line with the heel raised by
    ``toe_pitch``; both legs have the hip -> ankle length ``r`` (m) and meet at one hip height; the
    ankles are ``stance`` apart (m). With ``toe_pitch`` = 0 the pose is symmetric, a = asin(stance/2r).
    The leading angle is found by bisection on [0, asin(0.9)] (the stance grows with it there).
    """
    z_trail = toe_to_ankle * jnp.sin(toe_pitch) + ankle_height * jnp.cos(toe_pitch)  # ankle above floor

    def trail(a_lead):
        dz = jnp.clip(ankle_height + r * jnp.cos(a_lead) - z_trail, -r, r)
        return -jnp.arccos(dz / r)

    def gap(a_lead):
        return r * jnp.sin(a_lead) - r * jnp.sin(trail(a_lead)) - stance

    def bisect(_, lohi):
        lo, hi = lohi
        mid = 0.5 * (lo + hi)
        below = gap(mid) < 0.0
        return jnp.where(below, mid, lo), jnp.where(below, hi, mid)

    lo, hi = jax.lax.fori_loop(0, iters, bisect, (jnp.zeros_like(stance), jnp.zeros_like(stance) + jnp.arcsin(0.9)))
    a_lead = 0.5 * (lo + hi)
    return a_lead, trail(a_lead)


# MuJoCo Warp's buffers (sim.impl = "warp"): contacts, one buffer shared by the whole batch
# (naconmax counts all worlds: 8 foot spheres and 4 leg-leg pairs a walker, with room), and
# constraint rows per world (pyramidal cone: 4 rows a contact, plus joint limits).
WARP_CONTACTS_PER_WALKER = 24
WARP_NJMAX = 160


def resolve_tick_loop(setting: str, platform: str | None = None) -> str:
    """``sim.tick_loop``: "auto" is "scan_peel" on a CPU (measured faster on XLA:CPU), else "scan"."""
    if setting != "auto":
        return setting
    platform = platform or jax.local_devices()[0].platform
    return "scan_peel" if platform == "cpu" else "scan"


def require_warp() -> None:
    """Refuse sim.impl = "warp" with the install line when MJX cannot import warp-lang."""
    from mujoco.mjx import warp as mjxw

    if not mjxw.WARP_INSTALLED:
        raise RuntimeError("sim.impl = 'warp' needs MuJoCo Warp behind MJX: pip install "
                           "'mujoco-mjx[warp]' (warp-lang==1.18.0); not installed here")


def put_model(mj_model: mujoco.MjModel, impl: str, device=None) -> mjx.Model:
    """``mjx.put_model`` on backend ``impl``; on Warp without its "iterations limit" print, which a
    fixed small Newton iteration count (by design, sim.iterations) would trigger every step."""
    mx = mjx.put_model(mj_model, device=device, impl=impl)
    if impl == "warp":
        from mujoco.mjx.third_party.mujoco_warp._src.types import OverflowType

        o = mx.opt._impl
        mx = mx.replace(opt=mx.opt.replace(_impl=o.replace(warn_overflow=o.warn_overflow & ~int(OverflowType.ITERATIONS))))
    return mx


class Engine:
    """The robot in MJX plus the controller, ready to roll out batches of walkers."""

    def __init__(self, cfg: Config, devices: int | str | None = None):
        self.cfg = cfg
        if cfg.sim.impl == "warp" and devices not in (None, 1, "1"):  # Warp's one contact buffer
            raise UserError("sim.impl = 'warp' runs on one device: leave --devices at 1")  # spans the batch
        # Walker axis sharded over the first N local devices (devices > 1); 1 is the
        # single-device path, unchanged (same programs, same cache keys).
        self.devices = resolve_devices(devices)
        self.mesh = None
        if self.devices > 1:
            from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

            self.mesh = Mesh(np.array(jax.local_devices()[:self.devices]), ("walkers",))
            self._shard = NamedSharding(self.mesh, P("walkers"))  # batched leaves: axis 0 split
            self._repl = NamedSharding(self.mesh, P())  # unbatched ones (trip counts, frames)
        runtime.engine_started()  # the caches of the CLI's set-up, before anything compiles
        xla_cpu.use_cpu_cholesky(cfg.sim.cpu_cholesky)  # before anything compiles (CPU only)
        # sim.impl: MJX's JAX backend, or MuJoCo Warp behind MJX (warp-lang, imported by MJX
        # only here): its contacts have no fixed slots, so the feet are read through contact
        # sensors, the only sensors computed (JAX: none, the sensor stage is off).
        self.impl = cfg.sim.impl
        if self.impl == "warp":
            require_warp()
        self.mj_model = robot.build_model(cfg.robot, cfg.sim.physics(), contact_sensors=self.impl == "warp")
        if self.impl == "jax":
            self.mj_model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        # on this process's first device (MJX's default, jax.devices()[0], is process 0's
        # under jax.distributed)
        self.mx = put_model(self.mj_model, self.impl, device=jax.local_devices()[0])
        self.idx: RobotIndex = build_index(self.mj_model, self.impl)
        self.ctrl_dt = cfg.sim.control_dt
        self.substeps = cfg.sim.substeps
        self.tick_loop = resolve_tick_loop(cfg.sim.tick_loop)
        self.segment_ticks = CHUNK_TICKS * max(1, int(round(SEGMENT_S / self.ctrl_dt / CHUNK_TICKS)))
        self.planar = cfg.sim.planar
        self.variations = cfg.sim.variations
        self._var_cache = {}
        self._segment_cache = {}
        self._compiled = {}
        self.compile_count = 0  # segment programs prepared so far (one per batch shape)
        self.loaded_count = 0  # ... of which loaded whole from the executable cache (mjx_walk.aot)
        self.exec_cache = {}  # program -> "hit" / "miss" / "off" / "unsupported" (mjx_walk.aot)
        buf = np.empty(mujoco.mj_sizeModel(self.mj_model), np.uint8)
        mujoco.mj_saveModel(self.mj_model, None, buf)
        self._static = (hashlib.sha256(buf.tobytes()).hexdigest(), repr(cfg.robot), repr(cfg.sim))

    # ----------------------------------------------------------------- parameters
    def params_from_config(self, cfg: Config, walker: int = 0) -> WalkerParams:
        """One walker's parameter pytree from a config (seed offset by ``walker``).

        Leaves are host (numpy) arrays: building thousands of walkers must not cost one device
        transfer per scalar; ``stack``/``batch_params`` move each batched leaf to the device once.
        """
        kt, kv = _pad_knots(cfg.scenario.speed_profile)
        sc = cfg.scenario
        f32 = np.float32
        return WalkerParams(
            ctrl=to_params(cfg.controller),
            speed_t=np.asarray(kt, f32), speed_v=np.asarray(kv, f32),
            steady_start=f32(sc.steady_window_start),
            push_t=f32(sc.push.time), push_dur=f32(sc.push.duration),
            push_f=np.array([sc.push.force_x, sc.push.force_y, 0.0], f32),
            hand=np.array([sc.hand.release, sc.hand.fade, sc.hand.ramp, sc.hand.gain, sc.hand.lateral_gain,
                           sc.hand.force_max], f32),
            init_noise=f32(sc.init_noise), init_speed=f32(sc.init_speed),
            start_stand=f32(sc.start == "stand"), start_stance=f32(sc.start_stance),
            init_lateral_speed=f32(sc.init_lateral_speed),
            seed=np.uint32(sc.walker_seed(walker)),
            var_model=self._varied_fields(sc.variation) if self.variations else {},
            var_leg_length=f32(sc.variation.leg_length_scale), var_slope=f32(sc.variation.slope),
        )

    def _varied_fields(self, var) -> dict:
        """The model fields of the robot ``var`` makes (built on the host, cached per variation)."""
        key = dataclasses.astuple(dataclasses.replace(var, slope=0.0))
        if key not in self._var_cache:
            m = robot.build_model(var.robot(self.cfg.robot), self.cfg.sim.physics())
            self._var_cache[key] = {f: np.asarray(getattr(m, f), np.float32) for f in VARIED_FIELDS}
        return self._var_cache[key]

    @staticmethod
    def stack(params: Sequence[WalkerParams]) -> WalkerParams:
        """Batch a list of per-walker params along a new leading axis (stacked on the host)."""
        return jax.tree.map(lambda *xs: jnp.asarray(np.stack([np.asarray(x) for x in xs])), *params)

    def batch_params(self, cfg: Config, walkers: int | None = None) -> WalkerParams:
        """``walkers`` copies of one config's params with seeds seed, seed+1, ..."""
        n = walkers or cfg.scenario.walkers
        one = self.params_from_config(cfg, 0)
        batch = jax.tree.map(lambda x: np.broadcast_to(x, (n,) + np.shape(x)), one)
        seeds = np.array([cfg.scenario.walker_seed(i) for i in range(n)], np.uint64).astype(np.uint32)
        return jax.tree.map(jnp.asarray, batch.replace(seed=seeds))

    # ----------------------------------------------------------------- one walker
    def _init_one(self, p: WalkerParams, batch: int = 1) -> WalkerState:
        """One walker's initial state; ``batch``: the walkers initialised together (Warp's contact buffer)."""
        m = self.mj_model
        idx = self.idx
        lay = robot.root_layout(self.planar)
        stand = p.start_stand > 0.5
        qpos = jnp.asarray(robot.standing_qpos(self.cfg.robot, self.planar), jnp.float32)
        knee = jnp.asarray(idx.joint_qadr[idx.knee])
        hip_p = jnp.asarray(idx.joint_qadr[idx.hip[:, 2]])
        ank_p = jnp.asarray(idx.joint_qadr[idx.ankle_pitch])
        k = p.ctrl.knee_stance
        l1, l2 = idx.thigh_length, idx.calf_length
        r = jnp.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * jnp.cos(k))  # hip -> ankle, m
        delta = jnp.arctan2(l2 * jnp.sin(k), l1 + l2 * jnp.cos(k))  # thigh to hip-ankle line, rad
        # Leg-line angles: kick start both legs at 0; standing start the left ahead of the right by
        # start_stance, the right heel raised by stand_toe_pitch (on its toe).
        phi = jnp.where(stand, p.ctrl.stand_toe_pitch, 0.0)
        a_lead, a_trail = staggered_stance(jnp.where(stand, p.start_stance, 0.0), phi, r,
                                           idx.ankle_height, idx.toe_to_ankle)
        lines = jnp.stack([a_lead, a_trail])
        hip_pitch = lines + delta
        foot_pitch = jnp.stack([0.0, -phi])  # toe up > 0
        qpos = qpos.at[knee].set(k).at[hip_p].set(hip_pitch).at[ank_p].set(foot_pitch + k - hip_pitch)
        qpos = qpos.at[lay["qpos_z"]].add(-((l1 + l2) - r * jnp.cos(a_lead)))
        # scenario.variation: legs of another length stand as much higher (the hip-ankle line
        # scales with both segments; the controller's own geometry stays nominal)
        qpos = qpos.at[lay["qpos_z"]].add((p.var_leg_length - 1.0) * r * jnp.cos(a_lead))
        q_hold = qpos[jnp.asarray(idx.joint_qadr)]  # the pose before the noise (joint order)
        key = jax.random.PRNGKey(p.seed)
        noise = jax.random.normal(key, (len(idx.joint_qadr),)) * p.init_noise
        qpos = qpos.at[jnp.asarray(idx.joint_qadr)].add(noise)
        v0 = jnp.where(stand, 0.0, p.init_speed)
        qvel = jnp.zeros(m.nv, jnp.float32).at[lay["qvel_y"]].set(v0)
        if not self.planar:
            qvel = qvel.at[0].set(jnp.where(stand, 0.0, -p.init_lateral_speed))
        if self.impl == "warp":  # contacts: one buffer for the batch; constraint rows: per world
            d = mjx.make_data(m, impl="warp", naconmax=WARP_CONTACTS_PER_WALKER * batch, njmax=WARP_NJMAX)
        else:
            d = mjx.make_data(self.mx, impl="jax")
        d = d.replace(qpos=qpos, qvel=qvel)
        d = mjx.forward(self.mx, d)
        cst = initial_state(p.ctrl.f_init, q_hold=q_hold)
        cst = cst.replace(phase=jnp.where(stand, STAND, cst.phase).astype(jnp.int32))
        s = read_sensors(idx, self.mx, d)
        other = 1 - cst.stance
        # The first step is planned for the kick speed, or from standing for the target at t = 0.
        v_plan = jnp.where(stand, interp_speed(0.0, p.speed_t, p.speed_v), p.init_speed)
        cst = cst.replace(y_step=s.torso_com[1],
                          swing_p0=s.joint_anchor[jnp.asarray(idx.ankle_pitch)[other]],
                          swing_tar0=jnp.arctan2(s.torso_com[1] - s.heel_pos[0][1],
                                                 s.torso_com[2] - s.heel_pos[0][2]),
                          v_avg=v_plan)
        return WalkerState(data=d, ctrl=cst, acc=metrics.init_acc(s.torso_com[1]),
                           tick=jnp.asarray(0, jnp.int32))

    def control(self, p: WalkerParams, cst: ControllerState, d: mjx.Data, t, alive):
        """One walker's control tick from the data of the previous physics step (pure).

        Returns ``(sensors, out, cst, v_target, ctrl, xfrc)``: the joint torques ``ctrl`` are
        zero unless ``alive``; ``xfrc`` (nbody, 6) carries the scenario's push and hand (mjx_walk.hand) on the torso.
        ``mjx_walk.check`` runs this same function against MuJoCo C.
        """
        s = read_sensors(self.idx, self.mx, d)
        v_t = interp_speed(t, p.speed_t, p.speed_v)
        out, cst = control_step(p.ctrl, cst, s, t, v_t, self.idx, self.ctrl_dt)
        ctrl = jnp.where(alive, out.ctrl, 0.0)
        in_push = (t >= p.push_t) & (t < p.push_t + p.push_dur) & (p.push_t >= 0)
        f_hand = hand.hand_force(t, s.torso_com_vel, v_t, p.ctrl.start_time, *p.hand, self.idx.total_mass)
        xfrc = jnp.zeros((self.mj_model.nbody, 6)).at[self.idx.torso, :3].set(
            jnp.where(in_push, p.push_f, 0.0) + jnp.where(alive, f_hand, 0.0))
        return s, out, cst, v_t, ctrl, xfrc

    def walker_model(self, p: WalkerParams) -> mjx.Model:
        """The walker's own MJX model under ``scenario.variation`` (sim.variations on): foot-floor
        friction, torso and leg masses and inertias scaled, gravity tilted by the slope. Off: the
        shared model, unchanged."""
        if not self.variations:
            return self.mx
        g = float(np.linalg.norm(self.mj_model.opt.gravity))
        gravity = jnp.stack([0.0, -g * jnp.sin(p.var_slope), -g * jnp.cos(p.var_slope)])
        return self.mx.replace(**p.var_model, opt=self.mx.opt.replace(gravity=gravity))

    def fallen(self, s: Sensors):
        """The fall test: torso mass centre low or torso tilted past 60 degrees."""
        return (s.torso_com[2] < 0.55 * self.idx.leg_length + 0.25) | (s.torso_R[2, 2] < 0.5)

    def _tick(self, p: WalkerParams, ws: WalkerState, n_end) -> tuple[WalkerState, tuple]:
        t = ws.tick.astype(jnp.float32) * self.ctrl_dt
        alive = ~ws.acc.fell & ~ws.acc.diverged
        s, out, cst, v_t, ctrl, xfrc = self.control(p, ws.ctrl, ws.data, t, alive)
        d = ws.data.replace(ctrl=ctrl, xfrc_applied=xfrc)
        mx = self.walker_model(p)
        for _ in range(self.substeps):
            d = mjx.step(mx, d)
        # Divergence: a physics state that went non-finite (or past any physical speed) is not
        # kept; the walker's data stay frozen at its last good state from then on, its torques are
        # zero and its metrics withheld. (Its controller memory is not frozen: the same select on
        # the controller state made XLA:CPU set a push's end cause without its end flag again, the
        # miscompile control/phases.py works around; tests/test_metrics.py caught it.)
        good = (jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
                & (jnp.max(jnp.abs(d.qvel)) < DIVERGE_QVEL))
        frozen = ws.acc.diverged | ~good
        if self.impl == "warp":  # the integrated state only: a select over MuJoCo Warp's whole
            # Data (its contact buffers included) leaks a tracer out of its custom_vmap; the rest
            # of the Data is recomputed from this state by the next step
            d = d.replace(**{f: jnp.where(frozen, getattr(ws.data, f), getattr(d, f))
                             for f in ("qpos", "qvel", "act", "time")})
        else:
            d = jax.tree.map(lambda new, old: jnp.where(frozen, old, new), d, ws.data)
        fallen = self.fallen(s)
        power = jnp.sum(jnp.maximum(ctrl * s.qd, 0.0))
        lead = cst.stance
        ssp = (cst.phase == SSP_HEEL) | (cst.phase == SSP_TOE)
        f_on = p.ctrl.f_liftoff
        acc = metrics.update_acc(
            ws.acc, t=t, dt=self.ctrl_dt, tick=ws.tick, new_step=cst.new_step,
            v_step=cst.v_avg, vd_step=cst.vd_step,
            step_len=cst.step_length, capped=cst.cap_active, pushing=out.f_des > 0,
            push_err=out.push_dir_err, push_measured=out.push_loaded, f_lead=out.f_lead, power=power, y=s.torso_com[1],
            fallen=fallen, finite=good, steady_start=p.steady_start,
            push_end=cst.push_end, push_cause=cst.push_cause, push_time=cst.push_time,
            f_push=out.f_push_actual, f_cmd=out.f_des, ssp=ssp,
            heel_on=s.heel_force[lead] > f_on, toe_on=s.toe_force[lead] > f_on,
            heel_toe=(ws.ctrl.phase == SSP_HEEL) & (cst.phase == SSP_TOE), leg_gap=s.leg_gap,
            v=s.torso_com_vel[1], pelvis_yaw=euler_zmyx_angles(s.pelvis_R)[0])
        acc = jax.tree.map(lambda new, old: jnp.where(ws.tick < n_end, new, old), acc, ws.acc)  # past the end: kept
        ws = WalkerState(data=d, ctrl=cst, acc=acc, tick=ws.tick + 1)
        return ws, (s, out, v_t, xfrc[self.idx.torso, :3])

    def _frame(self, ws: WalkerState, s: Sensors, out: ControlOutput, v_t, ext_force) -> Frame:
        d = ws.data
        return Frame(
            t=ws.tick.astype(jnp.float32) * self.ctrl_dt, qpos=d.qpos, qvel=d.qvel, xpos=d.xpos, xquat=d.xquat,
            phase=ws.ctrl.phase, stance=ws.ctrl.stance, step=ws.ctrl.step, v_target=v_t,
            v_torso=s.torso_com_vel[1], v_step=ws.ctrl.v_avg, step_length=ws.ctrl.step_length,
            f_step=ws.ctrl.f_push, push_cause=ws.ctrl.push_cause, leg_gap=s.leg_gap,
            heel_force=s.heel_force, toe_force=s.toe_force,
            foot_force=s.foot_force, cop=s.cop, torso_com=s.torso_com, ext_force=ext_force, out=out)

    # ----------------------------------------------------------------- batches
    def shard(self, tree):
        """A batched pytree placed with its walker axis split over the mesh (one device: as is)."""
        return tree if self.mesh is None else jax.device_put(tree, self._shard)

    def replicate(self, tree):
        """An unbatched pytree placed on every device of the mesh (one device: as is)."""
        return tree if self.mesh is None else jax.device_put(tree, self._repl)

    def init(self, params: WalkerParams) -> WalkerState:
        """Initial states of a batch of walkers."""
        if "init" not in self._segment_cache:
            prec = self.cfg.sim.matmul_precision

            def init_b(params):
                n = jax.tree.leaves(params)[0].shape[0]  # static: Warp's contact buffer spans the batch
                with jax.default_matmul_precision(prec):  # sim.matmul_precision: see SimConfig
                    return jax.vmap(functools.partial(self._init_one, batch=n))(params)

            self._segment_cache["init"] = (jax.jit(init_b) if self.mesh is None else
                                           jax.jit(init_b, in_shardings=(self._shard,), out_shardings=self._shard))
        n = int(jax.tree.leaves(params)[0].shape[0])
        ckey = ("init", n)
        if ckey not in self._compiled:
            self._compiled[ckey], self.exec_cache["init"] = self._compile_cached(
                self._segment_cache["init"], (params,), self._static_key("init", n, 0))
        return self._compiled[ckey](params)

    def segment_fn(self, ticks: int, record: int) -> Callable:
        """The jitted segment: up to ``ticks`` control ticks for a batch, recording ``record`` walkers.

        ``fn(params, ws, n_chunks, n_end, decim) -> (ws, frames)`` runs ``n_chunks`` chunks of
        ``CHUNK_TICKS`` ticks (a ``fori_loop`` with a traced trip count around a ``lax.scan`` of
        fixed length), so that the run's length is data and one program serves every duration.
        Ticks from ``n_end`` on (the run's end, traced) still step the physics, to the end of
        their chunk, but leave the metrics as they were. With ``record > 0`` a frame of the first
        ``record`` walkers is written after every tick whose count is a multiple of ``decim``
        (traced) into a buffer of ``ticks + 1`` frames; the host keeps the filled ones.
        """
        key = (ticks, record)
        if key in self._segment_cache:
            return self._segment_cache[key]
        tick_b = jax.vmap(self._tick, in_axes=(0, 0, None))
        frame_b = jax.vmap(self._frame)
        prec = self.cfg.sim.matmul_precision
        k = CHUNK_TICKS

        peel = self.tick_loop == "scan_peel"  # k - 1 scanned ticks and one more (docs/benchmarks.md)
        unroll = self.cfg.sim.scan_unroll

        def segment(params, ws, n_chunks, n_end, decim):
            if record == 0:
                def chunk(i, w):
                    step = lambda w, _: (tick_b(params, w, n_end)[0], None)
                    w = jax.lax.scan(step, w, None, length=k - peel, unroll=unroll)[0]
                    return tick_b(params, w, n_end)[0] if peel else w

                with jax.default_matmul_precision(prec):  # every dot of the rollout, at trace time
                    ws = jax.lax.fori_loop(0, n_chunks, chunk, ws)
                return ws, None

            sel = lambda x: x[:record]
            fr0 = jax.eval_shape(lambda w: frame_b(*jax.tree.map(sel, (w, *tick_b(params, w, n_end)[1]))), ws)
            buf0 = jax.tree.map(lambda x: jnp.zeros((ticks + 1,) + x.shape, x.dtype), fr0)

            def tick_rec(carry, _):
                ws, buf, j = carry
                ws, rec = tick_b(params, ws, n_end)
                fr = frame_b(*jax.tree.map(sel, (ws, *rec)))
                buf = jax.tree.map(lambda b, f: jax.lax.dynamic_update_index_in_dim(b, f, j, 0), buf, fr)
                j = j + (ws.tick[0] % decim == 0).astype(jnp.int32)  # keep this slot on frame ticks
                return (ws, buf, j), None

            def chunk(i, carry):
                carry = jax.lax.scan(tick_rec, carry, None, length=k - peel, unroll=unroll)[0]
                return tick_rec(carry, None)[0] if peel else carry

            with jax.default_matmul_precision(prec):
                ws, buf, _ = jax.lax.fori_loop(0, n_chunks, chunk, (ws, buf0, jnp.int32(0)))
            return ws, buf

        if self.mesh is None:
            fn = jax.jit(segment, donate_argnums=(1,))
        else:  # walkers split over the mesh; the recorded frames (few walkers) gathered on every device
            sh, rp = self._shard, self._repl
            fn = jax.jit(segment, donate_argnums=(1,), in_shardings=(sh, sh, rp, rp, rp),
                         out_shardings=(sh, rp))
        self._segment_cache[key] = fn
        return fn

    def _compile_cached(self, fn, args, static) -> tuple[Callable, str]:
        """``aot.compile_cached``; Warp programs (FFI calls into warp-lang) are compiled, not stored."""
        if self.impl == "warp":
            return fn.lower(*args).compile(), "off"
        return aot.compile_cached(fn, args, static)

    def _static_key(self, program: str, walkers: int, record: int) -> dict:
        """What a stored program depends on besides code, versions and device (mjx_walk.aot)."""
        key = {"model": self._static[0], "robot": self._static[1], "sim": self._static[2],
               "program": program, "walkers": walkers, "recorded walkers": record}
        if self.mesh is not None:  # only when sharded: one device keeps today's key
            key["devices"] = self.devices
        return key

    def prepare(self, params: WalkerParams, record: int = 0, stage=None) -> WalkerState:
        """Initial states, with the init and segment programs compiled or loaded (``stage``: UI hook)."""
        n = int(jax.tree.leaves(params)[0].shape[0])
        ckey = (self.segment_ticks, record, n)
        todo = ckey not in self._compiled
        if todo and stage is not None:
            why = "sim.impl = warp" if self.impl == "warp" else aot.miss_reason(self._static_key("segment", n, record))
            label = ("loading the compiled rollout from the cache" if why is None else
                     "compiling the rollout (Warp programs are not stored)" if self.impl == "warp" else
                     f"compiling the rollout ({why}; cached for next time)")
            ctx = stage(label)
        else:
            ctx = contextlib.nullcontext()
        with ctx:
            ws = self.init(params)
            if todo:
                fn = self.segment_fn(self.segment_ticks, record)
                args = (params, ws, *self.replicate((jnp.int32(0), jnp.int32(0), jnp.int32(1))))
                self._compiled[ckey], self.exec_cache["segment"] = self._compile_cached(
                    fn, args, self._static_key("segment", n, record))
                self.compile_count += 1
                self.loaded_count += self.exec_cache["segment"] == "hit"
        return ws

    def run(self, params: WalkerParams, duration: float, record: int = 0, record_hz: float = 60.0,
            progress: Callable[[float, float, float], None] | None = None, stage=None,
            pad: bool = True) -> RunResult:
        """Roll out a batch for ``duration`` seconds.

        ``progress(sim_t, duration, wall_s)`` is called after each segment (``wall_s`` counts
        from the end of compilation); ``stage(text)`` returns a context manager around the
        compilation (a UI hook; not called when the program is already in memory). With ``pad``
        the batch is padded to the next power of two (``batch_bucket``) so that nearby batch
        sizes share one program; the padding walkers are dropped from the result. Ctrl-C between
        segments raises :class:`Interrupted` carrying the result so far.
        """
        n_walkers = int(jax.tree.leaves(params)[0].shape[0])
        if record > n_walkers:
            raise ValueError(f"record={record} exceeds the batch of {n_walkers} walkers")
        n_pad = batch_bucket(n_walkers) if pad else n_walkers
        n_pad = -(-n_pad // self.devices) * self.devices  # sharded: a whole number per device, pad or not
        if n_pad > n_walkers:
            params = jax.tree.map(
                lambda x: jnp.concatenate([x, jnp.broadcast_to(x[:1], (n_pad - n_walkers,) + x.shape[1:])]),
                params)
        rec = min(batch_bucket(record), n_pad) if record else 0
        n_ticks = self.cfg.sim.ticks(duration)
        decim = max(1, int(round(1.0 / (record_hz * self.ctrl_dt)))) if record else 1
        t0 = time.perf_counter()
        params = self.shard(params)
        ws = self.prepare(params, rec, stage)
        compiled = self._compiled[(self.segment_ticks, rec, n_pad)]
        compile_s = time.perf_counter() - t0
        n_seg = math.ceil(n_ticks / self.segment_ticks)
        dc, n_end = self.replicate((jnp.int32(decim), jnp.int32(n_ticks)))
        out_frames = []
        done = 0
        if progress is not None:
            progress(0.0, n_ticks * self.ctrl_dt, 0.0)
        try:
            for _ in range(n_seg):
                c0, done = done, min(done + self.segment_ticks, n_ticks)
                chunks = -(-(done - c0) // CHUNK_TICKS)
                ws, fr = compiled(params, ws, self.replicate(jnp.int32(chunks)), n_end, dc)
                if record:  # frames at tick counts in (c0, min(c0 + ran, n_ticks)], multiples of decim
                    k = done // decim - c0 // decim
                    out_frames.append(jax.tree.map(lambda x: np.asarray(x[:k, :record]), fr))
                if progress is not None:
                    jax.block_until_ready(ws.tick)
                    progress(done * self.ctrl_dt, n_ticks * self.ctrl_dt, time.perf_counter() - t0 - compile_s)
            jax.block_until_ready(ws.tick)
        except KeyboardInterrupt:
            try:  # the state of the last finished segment (None if Ctrl-C hit a call in flight)
                partial = self._result(params, ws, out_frames, record, n_walkers, t0, compile_s, done)
            except Exception:
                partial = None
            raise Interrupted(partial) from None
        return self._result(params, ws, out_frames, record, n_walkers, t0, compile_s, n_ticks)

    def _result(self, params, ws, out_frames, record, n_walkers, t0, compile_s, ticks) -> RunResult:
        wall = time.perf_counter() - t0
        if self.impl == "warp":  # MuJoCo Warp's private buffers (the batch's one contact buffer
            # among them) have no walker axis: kept whole, the rest cut to the walkers asked for
            impl_ = ws.data._impl
            ws = jax.tree.map(lambda x: x[:n_walkers], ws.replace(data=ws.data.replace(_impl=None)))
            ws = ws.replace(data=ws.data.replace(_impl=impl_))
        else:
            ws = jax.tree.map(lambda x: x[:n_walkers], ws)
        frames_all = None
        if record and out_frames:
            frames_all = jax.tree.map(lambda *xs: np.concatenate(xs), *out_frames)
        res = metrics.summarize(ws.acc, self.idx.total_mass, self.ctrl_dt,
                                 np.asarray(params.steady_start)[:n_walkers], ticks * self.ctrl_dt)
        return RunResult(state=ws, frames=frames_all, metrics=res, wall_s=wall, compile_s=compile_s,
                         ticks=ticks)
