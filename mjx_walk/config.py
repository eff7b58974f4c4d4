"""Typed settings of a run: robot, physics, controller gains, scenario, output.

TOML files in ``configs/`` fill these dataclasses through :mod:`mjx_walk.configio` (strict:
unknown keys, wrong types and impossible values are refused with the key's name).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

from mjx_walk.control.params import ControllerConfig
from mjx_walk.robot import PhysicsParams, RobotParams

# Ranges of the run's sizes (every float is also finite and within float32: configio).
MAX_WALKERS = 2 ** 20  # walkers in one batch: ~45 KB each on a GPU (docs/benchmarks.md), 47 GB
MAX_DURATION = 86400.0  # simulated seconds (one day; 8.64e7 ticks at 1 kHz, within int32)
MAX_KNOTS = 16  # speed-profile knots per walker (engine.MAX_KNOTS: the padded arrays)
SEED_MAX = 2 ** 32 - 1  # seeds are uint32 (seed + walker index for each walker)
MAX_SPEED = 3.0  # m/s: target speeds and initial speeds
MAX_PUSH_FORCE = 1e4  # N, per axis (~34 body weights)


def _in(name: str, v, lo, hi, unit: str = "", lo_open: bool = False) -> None:
    """Refuse ``v`` outside [lo, hi] (or (lo, hi]), naming the field and the range."""
    if (v <= lo if lo_open else v < lo) or v > hi:
        def num(x):
            return str(x) if isinstance(x, int) else f"{x:g}"

        rng = f"{'(' if lo_open else '['}{num(lo)}, {num(hi)}]"
        raise ValueError(f"{name} must be in {rng}{' ' + unit if unit else ''}, got {v!r}")


@dataclass(frozen=True)
class SimConfig(PhysicsParams):
    """``[sim]``: the solver options the model is compiled with (``robot.PhysicsParams``, defined
    there once) plus the control period and the engine's own settings."""

    control_dt: float = 0.001  # control period, s (paper's planner: 1 kHz)
    scan_unroll: int = 1  # lax.scan unroll of the tick loop's fixed-length inner scan (and bench's physics loop)
    # Shape of one chunk of the tick loop: "scan" = one lax.scan of CHUNK_TICKS ticks (the tick
    # is compiled once); "scan_peel" = a scan of CHUNK_TICKS - 1 ticks then one more tick (compiled
    # twice, measured faster on XLA:CPU); "auto" = scan_peel on a CPU, scan elsewhere.
    # Speed and compile time only: the trajectory is the same (tests/test_engine.py).
    tick_loop: Literal["auto", "scan", "scan_peel"] = "auto"
    # Per-walker robot and ground variations (scenario.variation: friction, masses, slope) in the
    # compiled program; off, the program is the one without them (a sweep or tune that varies
    # scenario.variation.* turns it on by itself).
    variations: bool = False
    # Precision of float32 matrix products (jax.default_matmul_precision). "default" lets XLA use
    # TF32 (10-bit mantissa) on Ampere/Hopper GPUs, a ~1e-3 relative error in every product of the
    # physics (Jacobians, mass matrix, Newton solve) and the controller; "highest" keeps float32.
    # No effect on CPUs, which always multiply in float32.
    matmul_precision: Literal["highest", "high", "default"] = "highest"
    # How batched Cholesky factorisations lower on a CPU: "xla" (a loop of plain XLA ops),
    # "lapack" (jaxlib's kernel, which deadlocks XLA's CPU thread pool at 64+ walkers), "auto"
    # (LAPACK up to 16 walkers, where it is faster; a hang was seen at 32; the loop above): xla_cpu.py.
    cpu_cholesky: Literal["auto", "xla", "lapack"] = "auto"
    # Physics backend: MJX's JAX implementation, or MuJoCo Warp behind MJX ("warp": needs
    # warp-lang==1.18.0, `pip install 'mujoco-mjx[warp]'`; runs on NVIDIA GPUs, and slowly on a
    # CPU; the feet are read through contact sensors; scenario variations are JAX-only).
    impl: Literal["jax", "warp"] = "jax"

    def validate(self) -> None:
        """Refuse physics settings that cannot run."""
        _in("timestep", self.timestep, 0.0, 0.01, "s", lo_open=True)
        _in("control_dt", self.control_dt, 0.0, 0.1, "s", lo_open=True)
        if self.control_dt < self.timestep:
            raise ValueError("control_dt must be >= timestep (physics step no longer than control period)")
        ratio = self.control_dt / self.timestep
        if abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"control_dt ({self.control_dt}) must be a whole multiple of timestep ({self.timestep})")
        if self.substeps > 1000:
            raise ValueError(f"control_dt / timestep must be <= 1000 physics steps per tick, got {self.substeps}")
        _in("iterations", self.iterations, 1, 1000)
        _in("ls_iterations", self.ls_iterations, 1, 1000)
        _in("scan_unroll", self.scan_unroll, 1, 1000)
        if len(self.contact_solref) != 2 or self.contact_solref[0] <= 0:
            raise ValueError("contact_solref must be [timeconst > 0, dampratio]")
        if len(self.self_collision_solref) != 2 or self.self_collision_solref[0] <= 0:
            raise ValueError("self_collision_solref must be [timeconst > 0, dampratio]")
        _in("self_collision_margin", self.self_collision_margin, 0.0, 0.05, "m")
        if self.impl == "warp" and self.variations:
            raise ValueError("sim.variations (per-walker models) runs on sim.impl = 'jax' only")

    def ticks(self, duration: float) -> int:
        """Control ticks in ``duration`` seconds (at least one): the one rounding rule."""
        return max(1, int(round(duration / self.control_dt)))

    @property
    def substeps(self) -> int:
        """Physics steps per control tick."""
        return int(round(self.control_dt / self.timestep))

    def physics(self) -> PhysicsParams:
        """The solver options as the robot builder takes them (PhysicsParams' own fields)."""
        return PhysicsParams(**{f.name: getattr(self, f.name) for f in dataclasses.fields(PhysicsParams)})


@dataclass(frozen=True)
class PushConfig:
    """One external push on the torso: start time (s), duration (s), force (N) in world X/Y."""

    time: float = -1.0  # < 0: no push
    duration: float = 0.1
    force_x: float = 0.0  # lateral (to the robot's right), N
    force_y: float = 0.0  # forward, N

    def validate(self) -> None:
        """Refuse a push of negative duration or of an absurd force."""
        _in("duration", self.duration, 0.0, MAX_DURATION, "s", lo_open=True)
        _in("time", self.time, -MAX_DURATION, MAX_DURATION, "s (< 0: no push)")
        _in("force_x", self.force_x, -MAX_PUSH_FORCE, MAX_PUSH_FORCE, "N")
        _in("force_y", self.force_y, -MAX_PUSH_FORCE, MAX_PUSH_FORCE, "N")


@dataclass(frozen=True)
class HandConfig:
    """The manual start's hand (mjx_walk/hand.py): a guiding force on the torso until ``release``."""

    release: float = -1.0  # the hand lets go at this time, s (< 0: no hand)
    fade: float = 1.0  # its force falls linearly to 0 over this time before the release, s
    ramp: float = 3.0  # its reference speed rises from 0 at controller.start_time to the target over this, s
    gain: float = 3.0  # forward force per kg of robot per m/s below the reference, 1/s
    lateral_gain: float = 3.0  # lateral force per kg of robot per m/s of lateral speed (damping), 1/s
    force_max: float = 100.0  # the hand's force magnitude capped at this, N

    def validate(self) -> None:
        """Refuse a hand of negative gain, fade or ramp, or of an absurd force."""
        _in("release", self.release, -MAX_DURATION, MAX_DURATION, "s (< 0: no hand)")
        _in("fade", self.fade, 0.0, MAX_DURATION, "s", lo_open=True)
        _in("ramp", self.ramp, 0.0, MAX_DURATION, "s", lo_open=True)
        _in("gain", self.gain, 0.0, 1e3, "1/s")
        _in("lateral_gain", self.lateral_gain, 0.0, 1e3, "1/s")
        _in("force_max", self.force_max, 0.0, MAX_PUSH_FORCE, "N")


@dataclass(frozen=True)
class VariationConfig:
    """Per-walker changes to the robot and the ground, applied to each walker's MJX model (data of
    one compiled program; needs ``sim.variations = true``): the robot builder makes the changed
    robot on the host and the model fields it changes travel with the walker. The controller
    keeps the nominal model: it is not told of the change (a robustness test, not a retuned
    robot)."""

    friction: float = -1.0  # foot-floor sliding friction (< 0: the robot's, robot.friction)
    torso_mass_scale: float = 1.0  # torso (head included) mass and inertia times this
    leg_mass_scale: float = 1.0  # thigh, calf and foot masses and inertias times this (both legs)
    leg_length_scale: float = 1.0  # thigh and calf lengths times this (the walker starts with its soles on the floor)
    slope: float = 0.0  # ground slope along the walking direction +Y, rad (> 0: uphill): gravity tilted in the floor's frame

    def robot(self, r):
        """The Table-1 robot these variations make of ``r`` (friction, masses, lengths)."""
        legs = self.leg_mass_scale
        return dataclasses.replace(
            r, friction=self.friction if self.friction >= 0 else r.friction,
            torso_mass=r.torso_mass * self.torso_mass_scale, thigh_mass=r.thigh_mass * legs,
            calf_mass=r.calf_mass * legs, foot_mass=r.foot_mass * legs,
            thigh_length=r.thigh_length * self.leg_length_scale,
            calf_length=r.calf_length * self.leg_length_scale)

    def validate(self) -> None:
        """Refuse variations no robot could have."""
        if not (self.friction < 0 or 0.05 <= self.friction <= 5.0):
            raise ValueError(f"friction must be within [0.05, 5] (or < 0: the robot's), got {self.friction}")
        _in("torso_mass_scale", self.torso_mass_scale, 0.2, 5.0)
        _in("leg_mass_scale", self.leg_mass_scale, 0.2, 5.0)
        _in("leg_length_scale", self.leg_length_scale, 0.7, 1.3)
        _in("slope", self.slope, -0.35, 0.35, "rad (about 20 degrees)")


@dataclass(frozen=True)
class ScenarioConfig:
    """What the walkers are asked to do, and for how long."""

    duration: float = 5.0  # simulated time, s
    # Target speed profile: (time s, speed m/s) knots, linear between, held after the last.
    speed_profile: tuple[tuple[float, ...], ...] = ((0.0, 0.5),)
    steady_start: float = -1.0  # start of the steady window for error metrics, s (< 0: last knot)
    walkers: int = 4
    seed: int = 0
    init_noise: float = 0.0  # std of initial joint-angle noise, rad
    # How the walk begins: "stand" (the paper's: standing still in a staggered stance, both feet
    # down, until controller.start_time, then the first push of the trailing leg) or "kick" (not
    # the paper's: single support on the left leg with a forward speed init_speed at t = 0).
    start: Literal["stand", "kick"] = "stand"
    start_stance: float = 0.25  # "stand": the left foot this far ahead of the right, m
    init_speed: float = 0.4  # "kick": forward speed given at t = 0, m/s
    # Lateral speed at t = 0 toward the first stance foot (left, -X): shifts the weight onto it
    # so the first swing starts like a periodic one (ignored in planar mode), m/s.
    init_lateral_speed: float = 0.1
    push: PushConfig = field(default_factory=PushConfig)
    hand: HandConfig = field(default_factory=HandConfig)  # the manual start's hand (off by default)
    variation: VariationConfig = field(default_factory=VariationConfig)

    def validate(self) -> None:
        """Refuse impossible durations, batch sizes, seeds, initial states and speed profiles."""
        _in("duration", self.duration, 0.0, MAX_DURATION, "s", lo_open=True)
        _in("walkers", self.walkers, 1, MAX_WALKERS, "(one batch; a sweep runs more in chunks)")
        _in("seed", self.seed, 0, SEED_MAX, "(uint32)")
        if self.seed + self.walkers - 1 > SEED_MAX:
            raise ValueError(f"seed + walkers - 1 must be <= {SEED_MAX} (walker i has seed + i), "
                             f"got {self.seed} + {self.walkers} - 1")
        _in("init_noise", self.init_noise, 0.0, 1.0, "rad")
        _in("init_speed", self.init_speed, -MAX_SPEED, MAX_SPEED, "m/s")
        _in("init_lateral_speed", self.init_lateral_speed, -MAX_SPEED, MAX_SPEED, "m/s")
        _in("steady_start", self.steady_start, -MAX_DURATION, MAX_DURATION, "s (< 0: the last knot)")
        if not 0.0 <= self.start_stance <= 0.6:
            raise ValueError(f"start_stance must be in [0, 0.6] m, got {self.start_stance}")
        if not self.speed_profile:
            raise ValueError("speed_profile needs at least one (time, speed) knot")
        if len(self.speed_profile) > MAX_KNOTS:
            raise ValueError(f"speed_profile has {len(self.speed_profile)} knots; at most {MAX_KNOTS}")
        last = -1.0
        for k in self.speed_profile:
            if len(k) != 2:
                raise ValueError(f"speed_profile knot {list(k)} must be [time, speed]")
            if k[0] <= last and last >= 0:
                raise ValueError("speed_profile times must increase")
            if k[1] < 0 or k[1] > MAX_SPEED:
                raise ValueError(f"target speed {k[1]} m/s out of range [0, 3]")
            _in("speed_profile time", k[0], -MAX_DURATION, MAX_DURATION, "s")
            last = k[0]

    def walker_seed(self, i: int) -> int:
        """Walker ``i``'s seed: ``seed + i`` (the one seed offset; uint32, see validate)."""
        return self.seed + i

    @property
    def steady_window_start(self) -> float:
        """Start of the steady window, s."""
        return self.steady_start if self.steady_start >= 0 else self.speed_profile[-1][0]


@dataclass(frozen=True)
class OutputConfig:
    """What is recorded."""

    record: int = 0  # number of walkers (the first ones) whose trajectory is recorded
    record_hz: float = 60.0  # trajectory decimation, Hz

    def validate(self) -> None:
        """Refuse negative record counts."""
        if self.record < 0:
            raise ValueError("record must be >= 0")
        _in("record_hz", self.record_hz, 0.0, 1e6, "Hz", lo_open=True)


@dataclass(frozen=True)
class Config:
    """A whole run."""

    robot: RobotParams = field(default_factory=RobotParams)
    sim: SimConfig = field(default_factory=SimConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def validate(self) -> None:
        """Cross-section checks."""
        if self.output.record > self.scenario.walkers:
            raise ValueError("output.record cannot exceed scenario.walkers")
        if self.scenario.variation != VariationConfig() and not self.sim.variations:
            raise ValueError("scenario.variation is set but sim.variations is off: set "
                             "sim.variations = true (the per-walker model is a separate program)")


def load(path=None, overrides=()) -> Config:
    """Load a TOML config with ``--set`` overrides (raises ``configio.ConfigError``)."""
    from mjx_walk import configio

    return configio.load_config(Config, path, overrides)
