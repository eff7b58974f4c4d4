"""All controller gains in one frozen dataclass that is also a JAX pytree (gains are traced data).

SI units throughout: N, m, s, rad. The laws and the reasons for each default are written down in
``docs/controller.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import numpy as np


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of every law; each field is a scalar that a sweep may batch."""

    # Ground push, eq. (2)-(6): f(i) = f(i-1) + (k1+k2) e(i-1) - k2 e(i-2).
    k1: float = 115.0  # N per (m/s), = k_p
    k2: float = 26.0  # N per (m/s), = k_d / T
    f_init: float = 150.0  # f(0), N
    f_start: float = 0.0  # standing start: the first push out of STAND (the manual start), N (0: f(0) = f_init); eq. (3) then starts from f_init
    f_min: float = 0.0  # switch (not the paper's): > 0 floors the push magnitude of eq. (3) at this, so a walker coasting above its target still pushes, N (0: off, eq. (3)'s f >= 0)
    push_sweep: float = 0.022  # the push ends when TAR over the leading heel has risen by this much since the push began, rad (sensor event)
    push_min_time: float = 0.02  # the trailing foot's lift-off ends the push only after this, s
    push_max_time: float = 0.30  # guard: longest push in one double support, s (ends on the timer)
    push_lead_force: float = 0.0  # switch (not the paper's): push only while the leading foot carries more than this, N (0: off)
    push_lateral_cut: float = 0.0  # switch (not the paper's): share in [0, 1] of the lateral (world X) part of eq. (6)'s P -> O direction taken out of the push, renormalised (1: a sagittal push), so a large push after a slow step does not shove the mass centre past the leading foot (0: off, eq. (6))
    push_tilt: float = 0.0  # switch (not the paper's): tilts eq. (6)'s P -> O direction forward (toward world +Y, the walking direction) in its vertical plane by this angle, rad, so a push from a trailing foot close behind the mass centre still has a forward part (0: off, eq. (6))
    push_stall_floor: float = 0.0  # switch (not the paper's): > 0 raises the push to at least this share of the eq. (5) cap (at the leg angle and speed now) while the pendulum's apex speed over the leading heel is under push_stall_speed (the mass centre will not get over it), and TAR's push end waits meanwhile (never on the manual start's push), share in [0, 1] (0: off, eq. (3)'s f(i) and TAR's end)
    push_stall_speed: float = 0.1  # push_stall_floor: apex speed over the leading heel under which the push is raised, m/s
    # Torso orientation, eq. (14)-(18).
    kp_torso: float = 400.0  # N m/rad
    kd_torso: float = 40.0  # N m s/rad
    k_vf: float = 1.7  # virtual force field multiple of gravity (>= 1)
    torso_pitch: float = 0.0  # desired forward lean of the torso, rad (0: upright, the paper's VI)
    lean_per_speed: float = 0.0  # switch (not the paper's): > 0 leans the torso forward by this much more per m/s of target speed above lean_speed0, rad s/m (0: off)
    lean_speed0: float = 1.0  # m/s: the target speed above which lean_per_speed leans the torso
    lean_per_push: float = 0.0  # switch (not the paper's): > 0 leans the torso forward by this much more per N of the step's push magnitude f(i) (eq. 3) above lean_push0, up to lean_push_max, so a walker whose push climbs toward the eq. (5) cap (uphill: the push alone cannot lift it, traced) leans into the slope; the controller is told nothing of the ground, rad/N (0: off)
    lean_push0: float = 170.0  # lean_per_push: f(i) above which the torso leans (level ground 0.4-1.2 m/s: f(i) 40-150 N on tuned_push_back), N
    lean_push_max: float = 0.3  # lean_per_push: the most it adds to the lean, rad
    # Pelvis orientation at the stance hip, eq. (19)-(22).
    kp_pelvis: float = 500.0  # N m/rad
    kd_pelvis: float = 50.0  # N m s/rad
    k_yaw_slip: float = 0.0  # switch (not the paper's): > 0 caps the stance-hip yaw torque at this share of the foot's friction couple (mu N x half span), N m per N m
    mu_adapt: float = 0.0  # switch (not the paper's): > 0 lowers the friction the k_yaw_slip cap assumes by this share of itself at each stance whose loaded foot turns on the floor by more than yaw_slip_turn since its touchdown (the estimate is a share of the model's mu) (0: off, the model's mu)
    yaw_slip_turn: float = 0.2  # mu_adapt: turn of the stance foot since touchdown, loaded in single support, past which it has slipped, rad (nominal floor: <= 0.06 at 0.69 m/s, <= 0.12 at 1.2 m/s; 0.14 lost 1.2 m/s)
    mu_recover: float = 0.05  # mu_adapt: rate at which the friction estimate returns toward the model's mu, share of the gap per second, 1/s
    mu_min_share: float = 0.3  # mu_adapt: floor of the friction estimate, share of the model's mu
    mu_skip_steps: float = 0.0  # mu_adapt: a turn counts only after this many steps from the start (the launch from standing turns the stance foot 0.2-0.7 rad on the nominal floor at 1.2 m/s, steps 2-8), steps (0: from the first touchdown)
    comp_full_waist: float = 0.0  # switch (not the paper's): > 0.5 compensates the whole waist torque (push part, eq. 9) and the other hip at the stance hip, not eq. (16) alone
    # Knee held fixed in stance and push.
    knee_stance: float = 0.05  # rad
    kp_knee: float = 600.0  # N m/rad
    kd_knee: float = 20.0  # N m s/rad
    # Swing leg as a function of TAR (ours, see docs/controller.md).
    kp_swing: float = 310.0  # N m/rad
    kd_swing: float = 32.0  # N m s/rad
    swing_height: float = 0.06  # foot clearance at mid swing, m
    step_length0: float = 0.065  # step length at zero speed, m (short steps: less impact loss, short SSP)
    step_length_gain: float = 0.16  # extra step length per m/s of average speed, s
    step_length_max: float = 0.8  # ceiling of the step-length law, m
    k_speed_place: float = 0.0  # switch (not the paper's): landing shift per m/s of speed above target, a second speed loop, s (0: off)
    step_capture: float = 0.0  # switch (ours, not the paper's): the sagittal landing point at most this share of the linear-inverted-pendulum capture distance v sqrt(h/g) ahead of the mass centre, so a slowed walker steps short enough to get over its new heel (< 1), never under the step law's floor ahead of the stance ankle (0: off)
    land_from_com: float = 0.0  # switch (not the paper's): > 0.5 lands half a step ahead of the mass centre instead of one step ahead of the stance ankle
    step_speed_apex: float = 0.0  # switch (not the paper's): weight in [0, 1] of the pendulum's apex speed (now) against the last step's average speed in the step-length law (0: off)
    stall_repush: float = 0.0  # switch (not the paper's): > 0.5 puts the swing foot back down where it is when the pendulum will not carry the walker over the stance heel, and that foot pushes again (the same stance)
    stall_speed: float = 0.08  # stall_repush: apex speed below which the single support has stalled, m/s
    repush_tar: float = 0.04  # stall_repush: the re-push runs until TAR over the stance heel reaches this, rad
    repush_eq3: float = 0.0  # stall_repush: > 0.5 makes the re-landing close a step for eq. (3) (the push force updated from the speed error since the last touchdown, as at a touchdown; not counted as a step), else the re-push keeps the last f(i)
    stall_step: float = 0.0  # switch (not the paper's): > 0.5 makes a stalled single support (stall_speed, as stall_repush) a backward step: the swing foot goes down repush_back behind the mass centre and becomes the stance foot; the old stance foot lifts without a push and lands at least half a step ahead of the mass centre, so the walker falls forward out of the stall instead of toppling sideways off one foot (needs repush_back > 0)
    repush_back: float = 0.0  # stall_repush: > 0 puts the swing foot down at least this far behind the mass centre (a backward step), so the re-push along P -> O (eq. 6) has a forward part, m (0: where the ankle is, the old law)
    lateral_catch: float = 0.0  # switch (not the paper's): > 0.5 lands the swing foot now, before TAR says so, when the lateral capture point runs past the stance sole toward the swing side by catch_offset
    catch_offset: float = 0.12  # lateral_catch: that distance, m
    swing_hurry_time: float = 0.0  # switch (not the paper's): > 0 once the lateral capture point runs past the stance sole toward the swing side by hurry_offset, the swing phase runs at least at (time since lift-off) / this, s, so the foot lands that soon (0: off, the swing on TAR alone)
    hurry_offset: float = 0.15  # swing_hurry_time: that distance, m (< 0: every swing, whatever the capture point: a clock floor under TAR's phase)
    hurry_cross: float = 0.0  # swing_hurry_time: > 0 also hurries a swing once the lateral capture point runs this far past the stance sole on its far side, where only a crossing step (step_width_min < 0) catches it, m (0: off, bit for bit)
    swing_min_sweep: float = 0.12  # smallest TAR range one swing sweeps (lift-off to landing), rad
    swing_xy_end: float = 0.8  # swing phase s at which the foot is over its landing point (<= 1)
    swing_reach: float = 0.0  # once the swing phase has ended (s = 1) without touchdown, the ankle target goes on down by this much per rad of TAR past the landing TAR, m/rad (0: off, the target stays 1 cm below the floor)
    reach_dead: float = 0.0  # swing_reach: the reach starts only this far past the landing TAR, so a landing that is a little late (the top of the range) does not push the foot down, rad (0: at the landing TAR)
    swing_width_min: float = 0.0  # while the feet overlap fore-aft, the swing ankle target at least this far to the swing side of the stance sole, m (0: off)
    uncross_behind: float = 0.0  # switch (not the paper's): > 0.5 holds the swing ankle target a foot length + uncross_back behind the stance sole, and out at the landing point's lateral position, while the swing sole, behind it, is less than swing_width_min to its own side and the landing point is not (a foot that lifts off across the stance foot comes round behind it)
    uncross_width: float = 1.0  # uncross_behind's hold only while the swing sole is less than min(swing_width_min, this) to its own side, m (1: swing_width_min, as before, bit for bit; 0: only a sole across the stance sole, not a narrow one)
    uncross_back: float = 0.05  # uncross_behind: the hold's ankle target this far more than a sole's length behind the stance sole, m
    k_yaw_swing: float = 0.0  # swing hip yaw target per rad of pelvis yaw (world), keeps the foot pointing ahead
    # Lateral balance (ours): landing at the capture point plus a step width.
    step_width: float = 0.03  # lateral landing offset from the capture point, m
    width_per_speed: float = 0.0  # switch (not the paper's): > 0 narrows step_width by this much per m/s of target speed above width_speed0 (never below 0), m s/m (0: off)
    width_speed0: float = 1.0  # m/s: the target speed above which width_per_speed narrows the step
    k_capture: float = 1.0  # multiple of the LIP capture-point offset v*sqrt(h/g)
    k_roll_place: float = 0.3  # landing shift per rad of pelvis roll, m/rad
    stall_widen: float = 0.0  # switch (not the paper's): > 0 lands the swing foot up to this much wider when the pendulum's orbital energy about the stance heel says the walker will stall behind the next heel (swing.stall_widening), so the long trailing-loaded push that follows leaves the lateral capture point inside the new stance sole, m (0: off)
    widen_speed: float = 0.15  # stall_widen: the predicted apex speed over the next heel under which the landing widens (fully at 0), m/s
    step_width_min: float = 0.0  # lateral distance swing-to-stance sole kept within [min, max], m
    step_width_max: float = 0.35
    # Stance ankle: pitch near passive, roll regulates the centre of pressure.
    flat_foot: float = 0.0  # switch (not the paper's): > 0.5 holds the stance sole level with a weak ankle (a point foot at the ankle) and lands the swing sole level
    kp_rocker: float = 1000.0  # two-point foot: stance ankle stiffness holding the sole perpendicular to the leg, N m/rad
    kd_rocker: float = 14.0  # N m s/rad
    rocker_offset: float = 0.0  # two-point foot: the sole held this much more toe-up than perpendicular to the leg, so the heel -> toe roll comes when the ankle is this far behind the hip, rad
    rocker_ramp_steps: float = 6.0  # rocker_offset reached linearly over this many steps from the start (0: at once)
    lip_trail_hold: float = 1.0  # > 0.5: through the landing impact the trailing ankle keeps its toe-support law, so the toe stays loaded into the push (ours; 0: limp, the toe popped up)
    lip_push: float = 0.0  # switch (not the paper's): > 0.5 the push (eq. 7-9, this step's f(i)) starts at touchdown and runs through the landing impact, not from its end, so a trailing toe unloaded by the impact's rebound is still pushed into the floor (0: off, the push in DSP only)
    k_pivot_ff: float = 0.7  # feed-forward share of the ground reaction's moment about the ankle, taken at the heel or toe (sub-phase)
    heel_strike_pitch: float = 0.0  # extra toe-up of the swing sole at landing, rad
    kp_ankle: float = 20.0  # flat_foot: N m/rad (foot flat tendency)
    kd_ankle: float = 1.0  # flat_foot: N m s/rad
    k_cop_roll: float = 40.0  # N m per rad of torso roll
    kd_cop_roll: float = 4.0  # N m s/rad
    k_cop_cp: float = 0.0  # stance COP lateral shift per m of capture point off its reference, m/m
    cop_cp_offset: float = 0.0  # capture-point reference inside the stance sole (toward swing side), m
    # Arms: swing opposite to the legs.
    kp_arm: float = 40.0  # N m/rad
    kd_arm: float = 2.0  # N m s/rad
    arm_swing: float = 0.5  # arm pitch per rad of opposite hip pitch
    # Phase-machine thresholds.
    f_contact: float = 30.0  # foot loaded above this normal force, N
    f_liftoff: float = 10.0  # foot unloaded below this, N
    lip_max_time: float = 0.05  # longest landing-impact phase, s
    min_swing_time: float = 0.15  # touchdown not accepted before this, s
    start_time: float = 0.5  # standing start: the manual start command (first push) at this time, s
    start_push_tar: float = 0.0  # standing start: the first push ends when TAR over the leading heel reaches this, rad (0: the mass centre over the heel)
    start_push_sweep: float = 0.0  # standing start: > 0 also ends the first push once TAR has risen by this since it began, as every later push ends on push_sweep, rad (0: start_push_tar alone)
    stand_com_ahead: float = 0.03  # standing on the trailing toe: the leading ankle holds the mass centre this far ahead of the leading heel, m
    stand_com_side: float = 0.0  # standing: the ankle rolls hold the mass centre this share of the way from the middle of the feet to the leading foot (0: the middle)
    stand_toe_pitch: float = 0.0  # standing start: the trailing foot stands on its toe, heel raised by this, rad (0: both soles flat, symmetric stance)
    # Standing test: > 0.5 holds the machine in DSP (both feet down, no push, no lift-off).
    stand_only: float = 0.0
    kp_stand: float = 600.0  # standing test: ankle-pitch torque per m of COM ahead of mid-feet, N m/m
    kd_stand: float = 200.0  # and per m/s of COM speed, N m s/m
    # Standing by joint hold (ours; controller.stand_hold_law), off at stand_hold_kp = 0:
    stand_hold_kp: float = 0.0  # standing: every leg joint held at the initial pose by a PD of this stiffness, N m/rad (0: the STAND laws above)
    stand_hold_kd: float = 20.0  # and this damping, N m s/rad
    stand_shift_side: float = 0.0  # standing hold: the pelvis moves this far toward the leading foot before the start, m
    stand_shift_ahead: float = 0.0  # standing hold: and this far forward, m
    stand_shift_time: float = 1.0  # standing hold: over this time, ending at start_time, s

    def validate(self) -> None:
        """Refuse gains that cannot make sense."""
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name in ("torso_pitch", "step_width_min", "heel_strike_pitch", "start_push_tar", "stand_com_ahead", "stand_shift_ahead", "rocker_offset", "hurry_offset"):  # may be < 0
                continue
            if v < 0:
                raise ValueError(f"{f.name} must be >= 0, got {v}")
        if self.k_vf < 1.0:
            raise ValueError(f"k_vf must be >= 1 (the paper's k_vf >= 1), got {self.k_vf}")
        if self.stand_com_side > 1.0:
            raise ValueError(f"stand_com_side must be within [0, 1], got {self.stand_com_side}")
        if self.stand_toe_pitch > 0.8:
            raise ValueError(f"stand_toe_pitch must be within [0, 0.8] rad, got {self.stand_toe_pitch}")
        if abs(self.start_push_tar) > 1.0:
            raise ValueError(f"start_push_tar must be within [-1, 1] rad, got {self.start_push_tar}")
        if self.stand_shift_side > 0.1 or abs(self.stand_shift_ahead) > 0.15:
            raise ValueError("stand_shift_side must be within [0, 0.1] m and stand_shift_ahead within "
                             f"[-0.15, 0.15] m, got {self.stand_shift_side}, {self.stand_shift_ahead}")
        if self.stand_shift_time <= 0.0:
            raise ValueError(f"stand_shift_time must be > 0 s, got {self.stand_shift_time}")
        if self.lean_push_max > 0.6:
            raise ValueError(f"lean_push_max must be within [0, 0.6] rad, got {self.lean_push_max}")
        if self.push_tilt > 0.6:
            raise ValueError(f"push_tilt must be within [0, 0.6] rad (past that the push leaves any floor's friction cone), got {self.push_tilt}")
        if self.push_stall_floor > 1.0:
            raise ValueError(f"push_stall_floor is a share of the eq. (5) cap within [0, 1], got {self.push_stall_floor}")
        if self.push_lateral_cut > 1.0:
            raise ValueError(f"push_lateral_cut is a share within [0, 1], got {self.push_lateral_cut}")
        if self.step_speed_apex > 1.0:
            raise ValueError(f"step_speed_apex is a weight within [0, 1], got {self.step_speed_apex}")
        if 0.0 < self.swing_hurry_time < 0.1:
            raise ValueError(f"swing_hurry_time must be 0 (off) or >= 0.1 s (a swing cannot land sooner), got {self.swing_hurry_time}")
        if self.swing_reach > 2.0:
            raise ValueError(f"swing_reach must be within [0, 2] m per rad of TAR, got {self.swing_reach}")
        if not 0.0 <= self.reach_dead <= 0.5:
            raise ValueError(f"reach_dead must be within [0, 0.5] rad of TAR, got {self.reach_dead}")
        if self.stall_step > 0.5 and self.repush_back <= 0.0:
            raise ValueError("stall_step needs repush_back > 0 m (how far behind the mass centre its backward step lands), "
                             f"got {self.repush_back}")
        if self.repush_tar > 0.3:
            raise ValueError(f"repush_tar must be within [0, 0.3] rad, got {self.repush_tar}")
        if self.step_length_max < 0.05:
            raise ValueError(f"step_length_max must be >= 0.05 m (the law's floor), got {self.step_length_max}")
        if self.f_liftoff >= self.f_contact:
            raise ValueError("f_liftoff must be below f_contact (hysteresis)")


jax.tree_util.register_dataclass(ControllerConfig)


def to_params(cfg: ControllerConfig) -> ControllerConfig:
    """Same dataclass with every gain as a host float32 array (traced data once jitted)."""
    return jax.tree.map(lambda v: np.asarray(v, np.float32), cfg)


def markdown_table() -> str:
    """The default gains as a Markdown table (name, default, unit comment from the source)."""
    import inspect

    src = inspect.getsource(ControllerConfig)
    notes = {}
    for line in src.splitlines():
        line = line.strip()
        if ":" in line and "=" in line and not line.startswith(("def", '"""', "#")):
            name = line.split(":")[0].strip()
            notes[name] = line.split("#", 1)[1].strip() if "#" in line else ""
    rows = ["| gain | default | meaning |", "|---|---|---|"]
    for f in dataclasses.fields(ControllerConfig):
        rows.append(f"| `{f.name}` | {f.default:g} | {notes.get(f.name, '')} |")
    return "\n".join(rows)


if __name__ == "__main__":
    import sys

    if "--markdown" in sys.argv:
        print(markdown_table())
