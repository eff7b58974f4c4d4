"""Swing leg, landing point, step length and lateral balance: the laws the paper leaves to ref. [9].

Our own designs (docs/controller.md gives the reasoning); TAR is the phase variable throughout.
"""

from __future__ import annotations

import jax.numpy as jnp

from mjx_walk.control.frames import G


def tar(torso_com, heel):
    """Tilting angle of the robot: sagittal angle of heel -> torso mass centre from vertical, rad (IV-A)."""
    d = torso_com - heel
    return jnp.arctan2(d[1], d[2])


STEP_FLOOR = 0.05  # the step-length law's floor, m


def step_length(v_avg, l0, gain, l_max=0.8):
    """Step length from the average speed, predetermined linear law L = l0 + gain * v within [0.05, l_max] (m)."""
    return jnp.clip(l0 + gain * v_avg, STEP_FLOOR, jnp.maximum(l_max, STEP_FLOOR))


def orbital_energy(v, y, height):
    """The linear inverted pendulum's orbital energy about its pivot, v^2 - (g/h) y^2, m^2/s^2
    (``v`` forward speed m/s, ``y`` mass centre ahead of the pivot m, ``height`` above it m, floored at 0.3)."""
    return v * v - G / jnp.maximum(height, 0.3) * y * y


def apex_speed(v, y, height):
    """Sagittal speed the mass centre will have over the stance foot, from the pendulum's orbital
    energy v^2 - (g/h) y^2 (conserved by a linear inverted pendulum, and to first order in y/h by a
    stiff-legged one), m/s; 0 when it will not get over (or moves backward). Once over the foot
    (y >= 0) the speed now: the walker's toe support and push break the pendulum there (its
    speed does not grow as the pendulum's would), so the energy would read a false 0.

    ``v``: forward speed (m/s); ``y``: mass centre ahead of the stance pivot (m, < 0 behind);
    ``height``: above the pivot (m).
    """
    before = jnp.sqrt(jnp.maximum(orbital_energy(v, y, height), 0.0))  # 0 when it will not get over (e <= 0)
    return jnp.where(v > 0.0, jnp.where(y >= 0.0, v, before), 0.0)


def step_speed(v_avg, v_apex, weight):
    """Speed the step-length law reads, m/s: the last step's average ``v_avg``, or with the
    ``step_speed_apex`` switch (``weight`` in [0, 1]) blended toward the apex speed now, so a push
    that slows or speeds the walker changes this step's length, not the next one's. 0: v_avg (bitwise)."""
    w = jnp.clip(weight, 0.0, 1.0)
    return jnp.where(w > 0.0, v_avg + w * (v_apex - v_avg), v_avg)


def landing_tar(length, height):
    """TAR at which the swing foot lands for a symmetric stance of step ``length`` (rad)."""
    return jnp.arctan2(0.5 * length, height)


def swing_progress(tar_now, tar0, tar_land, min_sweep=0.05):
    """Swing phase s in [0, 1] as a function of TAR.

    The swing sweeps from the lift-off TAR ``tar0`` to ``max(tar_land, tar0 + min_sweep)`` (rad):
    with short steps the push ends close to the landing TAR, and a floor on the sweep keeps the
    swing from being rushed (a rushed swing lands short and shakes the stance foot loose).
    """
    return jnp.clip((tar_now - tar0) / jnp.maximum(tar_land - tar0, min_sweep), 0.0, 1.0)


def hurried_progress(s_tar, t_swing, hurry, hurry_time):
    """Swing phase of a hurried swing (ours, ``swing_hurry_time``): at least ``t_swing`` (s since
    lift-off) / ``hurry_time`` (s) while ``hurry``, else the TAR phase ``s_tar`` unchanged."""
    s_clock = jnp.clip(t_swing / jnp.maximum(hurry_time, 1e-3), 0.0, 1.0)
    return jnp.where(hurry & (hurry_time > 0.0), jnp.maximum(s_tar, s_clock), s_tar)


def step_width_at(p, v_target):
    """Lateral landing offset from the capture point at this target speed, m (ours): ``step_width``,
    narrowed with ``width_per_speed`` > 0 by that much per m/s of target above ``width_speed0``
    (never below 0); off (0), ``step_width`` itself, bit for bit (the cut is then exactly 0)."""
    cut = jnp.clip(p.width_per_speed * jnp.maximum(v_target - p.width_speed0, 0.0), 0.0, p.step_width)
    return p.step_width - cut


def stall_widening(v, y, height, widen, v_stall):
    """Extra lateral landing offset for a step the pendulum will stall on (ours, ``stall_widen``), m.

    The orbital energy about the stance pivot, v^2 - (g/h) y^2 (``v`` forward speed m/s, ``y``
    mass centre ahead of the pivot m, ``height`` above it m), is also the squared apex speed over
    the next heel of a symmetric stance (the pendulum's energy at a touchdown halfway between the
    feet). While its root is under ``v_stall`` (m/s) the walker will stall behind the next heel,
    and the long, trailing-loaded push that follows carries the mass centre sideways past the new
    stance sole; the landing then moves out by up to ``widen`` (m), linearly in the shortfall.
    0: no widening (bitwise).
    """
    v_next = jnp.sqrt(jnp.maximum(orbital_energy(v, y, height), 0.0))
    share = jnp.clip(1.0 - v_next / jnp.maximum(v_stall, 1e-6), 0.0, 1.0)
    return jnp.where(widen > 0.0, widen * share, 0.0)


def landing_point(com, com_vel, length, v, v_target, side_sign, roll, p, stance_x=None, stance_ankle_y=None,
                  extra_width=0.0, after_back_step=False):
    """Sagittal and lateral landing target of the swing ankle (world X, Y), m.

    Y: one step length ahead of the stance ankle (``stance_ankle_y``: the heel-to-heel step is
    then the law's L), or with the ``land_from_com`` switch half a step ahead of the mass centre;
    plus ``k_speed_place`` x the speed error (a second speed loop, 0 in the paper's setting); with
    ``step_capture`` = k > 0 at most k v sqrt(h/g) ahead of the mass centre (the LIP capture point
    for k = 1: for k < 1 the pendulum gets over the new foot), not nearer the stance ankle than
    the law's floor. After a backward step (``after_back_step``, ``stall_step``: the stance ankle
    is behind the mass centre) at least half a step ahead of the mass centre, land_from_com's point.
    X: the LIP capture point x + k_capture * vx * sqrt(h/g), plus the step width
    (``step_width_at``, plus ``extra_width`` m: ``stall_widening``) to the swing side, plus a shift
    along the pelvis roll read by the orientation sensor; the lateral distance to the stance sole is clipped to
    [step_width_min, step_width_max].
    """
    h = jnp.maximum(com[2], 0.3)
    y_com = com[1] + 0.5 * length
    y = y_com if stance_ankle_y is None else jnp.where(p.land_from_com > 0.5, y_com, stance_ankle_y + length)
    y = y + p.k_speed_place * (v - v_target)
    if stance_ankle_y is not None:  # step_capture: short enough for the pendulum to get over it
        y_cap = jnp.maximum(com[1] + p.step_capture * com_vel[1] * jnp.sqrt(h / G), stance_ankle_y + STEP_FLOOR)
        y = jnp.where(p.step_capture > 0.0, jnp.minimum(y, y_cap), y)
    y = jnp.where(after_back_step, jnp.maximum(y, y_com), y)
    x = (com[0] + p.k_capture * com_vel[0] * jnp.sqrt(h / G) + side_sign * step_width_at(p, v_target)
         - p.k_roll_place * roll)
    x = x + side_sign * extra_width
    if stance_x is not None:  # keep the feet apart (no crossing) and the stance within reach
        w = jnp.clip(side_sign * (x - stance_x), p.step_width_min, p.step_width_max)
        x = stance_x + side_sign * w
    return x, y


def put_down_target(x_land, ankle_y, com_y, ground_z, ankle_height, back=0.0):
    """Swing ankle target of a foot put down before TAR says so (``stall_repush``, ``lateral_catch``;
    ours), m: at the lateral landing point ``x_land``, 1 cm below the floor, sagittally where the
    ankle is (``ankle_y``), or with ``back`` > 0 at least that far behind the mass centre ``com_y``
    (a backward step, ``repush_back``), so the re-push along P -> O (eq. 6) has a forward part."""
    y = jnp.where(back > 0.0, jnp.minimum(ankle_y, com_y - back), ankle_y)
    return jnp.stack([x_land, y, ground_z + ankle_height - 0.01])


def swing_target(s, p0, x_land, y_land, ground_z, ankle_height, clearance, xy_end=1.0, reach=0.0):
    """Swing ankle target along the TAR phase s: smooth in X/Y, a sine arch in Z, then down (m).

    The horizontal smoothstep finishes at s = ``xy_end`` (<= 1) so the PD-tracked foot is over its
    landing point before the arch brings it down at s = 1. From s = 1 the target is 1 cm below the
    floor and ``reach`` (m, >= 0) further down: a foot that has not touched down goes on reaching
    for the floor (``reach_depth``).
    """
    u = jnp.clip(s / jnp.maximum(xy_end, 0.1), 0.0, 1.0)
    w = u * u * (3.0 - 2.0 * u)  # smoothstep
    x = p0[0] + (x_land - p0[0]) * w
    y = p0[1] + (y_land - p0[1]) * w
    arch = jnp.sin(jnp.pi * (0.2 + 0.8 * s))
    z = jnp.where(s < 1.0, ground_z + ankle_height + clearance * arch, ground_z + ankle_height - 0.01 - reach)
    return jnp.stack([x, y, z])


def reach_depth(tar_now, tar0, tar_land, min_sweep, reach_per_rad, dead=0.0):
    """How far below its landing target a swing foot that has not touched down reaches (m, ours):
    ``reach_per_rad`` (m/rad) per rad of TAR past the end of the swing's sweep (``swing_progress``)
    and past ``dead`` (rad, ``reach_dead``: a landing that is only a little late does not reach).

    The swing ends on TAR, not on contact: a leg shorter than the controller's model, or a floor
    lower than the stance foot's, leaves the foot hanging above the floor at s = 1 while the walker
    tips on over its stance foot. Reaching on along TAR keeps the phase variable the clock.
    """
    tar_end = tar0 + jnp.maximum(tar_land - tar0, min_sweep)
    return reach_per_rad * jnp.maximum(tar_now - tar_end - dead, 0.0)


def passing_clearance(target, swing_sole, stance_sole, side_sign, width_min, overlap):
    """Swing ankle target kept ``width_min`` (m) to the swing side of the stance sole while the
    feet overlap fore-aft (ours): the swing foot passes beside the stance foot, not through it.

    ``overlap`` (m): the fore-aft distance between the soles below which they overlap (a foot
    length); the floor fades in over the 5 cm before it. ``side_sign``: +1 when the swing leg is
    on +X. Away from the stance foot, and with ``width_min`` 0, the target is unchanged (bitwise).
    """
    dy = jnp.abs(swing_sole[1] - stance_sole[1])
    w = jnp.clip((overlap + 0.05 - dy) / 0.05, 0.0, 1.0)
    d = side_sign * (target[0] - stance_sole[0])  # lateral distance, > 0 on the swing side
    x = stance_sole[0] + side_sign * (d + w * jnp.maximum(width_min - d, 0.0))
    return jnp.asarray(target).at[0].set(jnp.where(width_min > 0.0, x, target[0]))  # 0: exactly off


def uncross_behind(target, swing_sole, stance_sole, side_sign, width_min, back, on, x_land, start=None):
    """Swing ankle target held ``back`` (m) behind the stance sole, and out at the landing point's
    lateral ``x_land`` (m) at once, while the swing sole, still behind the stance sole, is not yet
    ``width_min`` (m) to its own side (ours, ``uncross_behind``): a foot that lifts off across the
    stance foot (after a crossing step) comes round behind it, out first and forward after,
    instead of through it.

    ``side_sign``: +1 when the swing leg is on +X. With ``on`` false, the swing sole already to
    its side or level with the stance sole, or a landing point itself across (a crossing step),
    the target is unchanged (bitwise). ``start`` (m, default ``width_min``): the hold applies only
    while the swing sole is less than ``min(width_min, start)`` to its own side; 0 holds only a
    foot across the stance sole, not one that is merely narrow (``uncross_width``).
    """
    d = side_sign * (swing_sole[0] - stance_sole[0])  # > 0: the swing sole on its own side
    d_land = side_sign * (x_land - stance_sole[0])
    below = width_min if start is None else jnp.minimum(width_min, start)
    held = on & (d < below) & (swing_sole[1] < stance_sole[1]) & (d_land >= width_min)
    out = jnp.stack([x_land, jnp.minimum(target[1], stance_sole[1] - back), target[2]])
    return jnp.where(held, out, jnp.asarray(target))


def leg_ik(d_hip_ankle, l1, l2):
    """Hip roll, hip pitch, knee flexion that put the ankle at ``d`` from the hip (pelvis frame), rad."""
    dx, dy, dz = d_hip_ankle[0], d_hip_ankle[1], d_hip_ankle[2]
    roll = jnp.arctan2(dx, -dz)
    r = jnp.sqrt(dx**2 + dz**2)
    dist = jnp.clip(jnp.sqrt(dy**2 + r**2), 0.1, l1 + l2 - 1e-3)
    cos_in = jnp.clip((l1**2 + l2**2 - dist**2) / (2 * l1 * l2), -1.0, 1.0)
    knee = jnp.pi - jnp.arccos(cos_in)
    alpha = jnp.arccos(jnp.clip((l1**2 + dist**2 - l2**2) / (2 * l1 * dist), -1.0, 1.0))
    pitch = jnp.arctan2(dy, r) + alpha
    return roll, pitch, knee


def leg_fk(roll, pitch, knee, l1, l2):
    """Hip -> ankle vector (pelvis frame, m) of hip roll, hip pitch, knee flexion (rad): the inverse of ``leg_ik``."""
    dist = jnp.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * jnp.cos(knee))
    alpha = jnp.arccos(jnp.clip((l1**2 + dist**2 - l2**2) / (2 * l1 * dist), -1.0, 1.0))
    elev = pitch - alpha
    r = dist * jnp.cos(elev)
    return jnp.stack([r * jnp.sin(roll), dist * jnp.sin(elev), -r * jnp.cos(roll)])


def cop_roll_torque(roll, roll_rate, normal_force, half_width, k, kd):
    """Stance ankle-roll torque that moves the COP against the torso roll, saturated to the foot (N m)."""
    tau = k * roll + kd * roll_rate
    lim = 0.8 * jnp.maximum(normal_force, 0.0) * half_width
    return jnp.clip(tau, -lim, lim)


def cop_lateral_torque(com_x, com_vx, height, sole_x, swing_sign, normal_force, half_width, k, offset):
    """Stance ankle-roll torque that puts the COP under the lateral LIP capture point (N m).

    Capture point x_cp = x + vx sqrt(h/g) (m). The desired COP sits ``k`` times the capture point's
    distance from a reference ``offset`` (m) inside the stance sole (toward the swing side,
    ``swing_sign`` = +1 when the swing leg is on +X), saturated to the foot. An ankle-roll torque
    +tau pushes the leg (and the COM) to +X, i.e. moves the COP to -X: tau = -f_n * d_cop.
    """
    x_cp = com_x + com_vx * jnp.sqrt(jnp.maximum(height, 0.3) / G)
    lim = 0.8 * half_width
    d = jnp.clip(k * (x_cp - (sole_x + swing_sign * offset)), -lim, lim)
    return -jnp.maximum(normal_force, 0.0) * d
