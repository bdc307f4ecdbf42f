#!/usr/bin/env python3
"""The largest torso push any stepping controller can catch on this robot: N-step capturability.

Koolen, de Boer, Rebula, Goswami, Pratt, "Capturability-based analysis and control of legged
locomotion, Part 1", IJRR 2012, for the linear inverted pendulum with a finite foot. The
instantaneous capture point (ICP, capwalk's CP) obeys xi' = omega (xi - p) with the ZMP p anywhere
in the support sole. A torso impulse J moves it by J / (m omega) at once. With the ZMP held at the
sole's edge towards the push (the most a foot can do), an ICP offset e from the stance ankle grows
to r + (e - r) exp(omega t) in t. A step places the next ankle at most `reach` further; the robot
is caught once the ICP is within a sole's edge of the stance ankle (0-step capturable). The
largest e0 caught within n steps follows backwards from d0 = r:

    d_n = r + (d_{n-1}' + reach - r) exp(-omega t_step)

(d_{n-1}' for the next stance foot, whose edge and reach in the push's direction can differ:
sideways the feet alternate and may not cross). This script evaluates it for pushes while
stepping in place, 0.1 s into a 0.4 s single support (the push tables of docs/stepping.md), with
the configuration's reach (`[step_adjustment]`) and pendulum (`posture.zc`), the model's mass and
the soles of ../shared/reference/darwin-op.md §1.6, under two swing speeds: the configured
`max_foot_speed` and an optimistic 1 m/s (near an MX-28's no-load speed over the leg). Every
assumption favours the robot: no torso rotation, no servo lag, the ZMP at the very edge of the
sole, instant double supports but `min_double_support`.

usage: scripts/capturability.py [CONFIG.toml]   (default assets/config/default.toml)
"""

import math
import re
import sys
import tomllib

config_path = sys.argv[1] if len(sys.argv) > 1 else "assets/config/default.toml"
with open(config_path, "rb") as f:
    config = tomllib.load(f)
with open("assets/robot/darwin-op.urdf") as f:
    MASS = sum(float(m) for m in re.findall(r'<mass value="([0-9.eE+-]+)"', f.read()))

G = 9.81
ZC = config["posture"]["zc"]
OMEGA = math.sqrt(G / ZC)
ADJ = config["step_adjustment"]
REACH_X = ADJ["max_forward"]
MIN_SIDE, MAX_SIDE = ADJ["min_side"], ADJ["max_side"]
MIN_SS = ADJ["min_single_support"]
MIN_DS = config["limits"]["min_double_support"]
STANCE = config["posture"]["stance_width"]
# Sole edges from the ankle axis (darwin-op.md §1.6: 0.105 m long, centre 1 mm back; 0.066 m wide,
# centre 11 mm outboard), m.
TOE, HEEL, OUTER, INNER = 0.0515, 0.0535, 0.044, 0.022


def steps_needed(direction, foot_speed, first_landing_s=None, n_max=6):
    """The largest ICP offset caught, m, from the stance ankle, with up to n_max steps.
    `direction`: +x, -x, +y (towards the swing foot), -y (over the support
    foot); right foot supporting, left swinging."""
    # For each step k (0 = the stance foot at the push): the sole edge towards the push, the
    # farthest the next foot can land in that direction from this one, and how long this foot
    # stands before the next lands.
    def edge(k):
        if direction in ("+x", "-x"):
            return TOE if direction == "+x" else HEEL
        # Sideways: k even = the right foot, odd = the left. Towards +y the right foot's inner
        # edge and the left's outer edge face the push; towards -y the other way.
        right = k % 2 == 0
        return (INNER if right else OUTER) if direction == "+y" else (OUTER if right else INNER)

    def reach(k):
        if direction in ("+x", "-x"):
            return REACH_X
        right = k % 2 == 0
        # From the right foot the left lands MIN_SIDE..MAX_SIDE to its left; from the left the
        # right lands MIN_SIDE..MAX_SIDE to its right: towards -y.
        return MAX_SIDE if (right == (direction == "+y")) else -MIN_SIDE

    def travel(k):
        # How far the foot that lands next moves. At the push (k = 0) the swing foot is beside
        # the stance foot (stepping in place, 0.1 s into the swing): in x it goes `reach`,
        # sideways from the stance width to the landing's lateral distance. Later the trailing
        # foot goes from behind the stance foot to ahead of it: twice the reach in x; sideways
        # from one lateral distance to the other.
        if direction in ("+x", "-x"):
            return REACH_X if k == 0 else 2 * REACH_X
        if k == 0:
            return abs(abs(reach(0)) - STANCE)
        return MAX_SIDE - MIN_SIDE

    def stand_time(k):
        # Foot k stands until the next lands. At the push: as soon as the swing foot can get
        # there (timing adaptation at its best), not before the single support's minimum.
        # Later: a double support, then the next foot's whole swing.
        swing = travel(k) / foot_speed
        if k == 0:
            if first_landing_s is not None:
                return max(first_landing_s, swing)
            return max(MIN_SS - 0.1, swing)
        return MIN_DS + max(MIN_SS, swing)

    # Backwards from the last step: d = the largest ICP offset (from foot k's ankle, in the push's
    # direction) that foot k can still bring to rest with the steps left.
    d = edge(n_max)
    for k in range(n_max - 1, -1, -1):
        r = edge(k)
        d = max(r, r + (d + reach(k) - r) * math.exp(-OMEGA * stand_time(k)))
    return d


TARGETS = {"+x": 2.4, "-x": 2.4, "+y": 4.4, "-y": 2.4}
print(
    f"m = {MASS:.3f} kg, Zc = {ZC} m, omega = {OMEGA:.2f} 1/s: a push of 1 N*s moves the ICP "
    f"{100 / (MASS * OMEGA):.2f} cm"
)
print(
    f"reach: {100 * REACH_X:.0f} cm forward/back, sideways {100 * MIN_SIDE:.0f}..{100 * MAX_SIDE:.0f} cm "
    f"between the ankles; single support >= {MIN_SS} s, double support >= {MIN_DS} s"
)
print(
    "| push | swing speed | first landing | largest ICP offset caught | largest push caught, "
    "ICP at the ankle | the same, ICP at the sole's far edge | issue 13's target |"
)
print("|---|---|---|---|---|---|---|")
# The swing speed, and when the first foot lands: as soon as it can get there, or when the
# single support ends as planned (0.3 s after the push; capwalk's default, `timing = false`).
CASES = [
    (ADJ["max_foot_speed"], None, "as soon as it can"),
    (ADJ["max_foot_speed"], 0.3, "as planned, 0.3 s after the push"),
    (1.0, None, "as soon as it can"),
]
for foot_speed, first, when in CASES:
    for direction in ("+x", "-x", "+y", "-y"):
        d = steps_needed(direction, foot_speed, first)
        # Where the ICP is at the push: near the stance ankle 0.1 s into the single support of
        # stepping in place; at the most, for any gait, at the sole's far edge (beyond it the
        # robot would be falling the other way). The push adds J / (m omega).
        far = {"+x": HEEL, "-x": TOE, "+y": OUTER, "-y": INNER}[direction]
        j_ankle = d * MASS * OMEGA
        j_any = (d + far) * MASS * OMEGA
        print(
            f"| {direction} | {foot_speed:.1f} m/s | {when} | {100 * d:.1f} cm | "
            f"{j_ankle:.1f} N*s | {j_any:.1f} N*s | {TARGETS[direction]} N*s |"
        )
