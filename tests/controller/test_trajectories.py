import math
import random
import zlib

import pytest

from controller.wmr.trajectories import (
    ArcLengthProfile,
    Circle,
    Leaf,
    Reference,
    ThesisCircle,
    Waypoints,
    Zigzag,
    make_trajectory,
    waypoints_from_rows,
)

TRAJECTORIES = {
    "circle": Circle(radius=1.5, speed=0.4, center=(1.0, -2.0), start_angle=0.3, ramp_s=2.0),
    "circle_cw_noramp_down": Circle(radius=0.5, speed=0.15, ccw=False, laps=2.0, t0=1.0, ramp_down=False),
    "thesis_circle": ThesisCircle(),
    "thesis_circle_ramped": ThesisCircle(ramp_s=3.0),
    "leaf": Leaf(),
    "leaf_tangent": Leaf(t_offset=0.0, heading="tangent", rate_deg_s=5.0),
    "leaf_ramped": Leaf(t_offset=0.5, ramp_s=4.0, rate_deg_s=3.0),
    "zigzag": Zigzag(
        segment_length=2.0,
        angle_deg=30.0,
        n_segments=5,
        speed=0.5,
        ramp_s=1.5,
        turn_s=2.0,
        start=(1.0, 1.0),
        heading0=0.4,
    ),
    "waypoints": Waypoints(
        [(0, 0), (1, 0), (1, 1), (0.2, 0.1), (0.3, 0.1)], speed=0.3, ramp_s=1.0, turn_s=1.5, initial_heading=2.0
    ),
}


def _near_kink(traj, t, h):
    """Times where a trajectory's second derivative legitimately jumps."""
    kinks = []
    if isinstance(traj, Waypoints):
        for _kind, _a, _phi, _d, prof in traj._phases:
            kinks += [prof.t0, prof.t0 + prof.ramp_s, prof.t_cruise_end, prof.t_end]
    for prof in (getattr(traj, "profile", None), getattr(traj, "_profile", None)):
        if prof is not None:
            kinks += [prof.t0, prof.t0 + prof.ramp_s, prof.t_cruise_end, prof.t_end]
    if isinstance(traj, Leaf):  # heading jumps by pi at the tips ("travel")
        th_rate = math.radians(traj.rate_deg_s)
        kinks += [traj.t_offset + k * math.pi / th_rate for k in range(-1, 4)]
    return any(abs(t - k) < 3 * h for k in kinks)


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_finite_differences_match_derivatives(name):
    traj = TRAJECTORIES[name]
    rng = random.Random(zlib.crc32(name.encode()))
    h = 1e-4
    T = min(traj.duration, 400.0)
    checked = 0
    for _ in range(400):
        t = rng.uniform(-0.5, T + 1.0)
        if _near_kink(traj, t, h):
            continue
        rm, r0, rp = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
        assert isinstance(r0, Reference)
        assert all(isinstance(v, float) for v in r0)
        for p, d, dd in (("x", "dx", "ddx"), ("y", "dy", "ddy"), ("phi", "dphi", "ddphi")):
            fd1 = (getattr(rp, p) - getattr(rm, p)) / (2 * h)
            fd2 = (getattr(rp, d) - getattr(rm, d)) / (2 * h)
            fdd = (getattr(rp, p) - 2 * getattr(r0, p) + getattr(rm, p)) / h**2
            assert fd1 == pytest.approx(getattr(r0, d), abs=1e-6), (name, t, p)
            assert fd2 == pytest.approx(getattr(r0, dd), abs=1e-6), (name, t, d)
            assert fdd == pytest.approx(getattr(r0, dd), abs=2e-3), (name, t, p)
        checked += 1
    assert checked > 300


@pytest.mark.parametrize("name", sorted(TRAJECTORIES))
def test_heading_is_direction_of_travel(name):
    traj = TRAJECTORIES[name]
    rng = random.Random(7)
    for _ in range(300):
        t = rng.uniform(0.0, min(traj.duration, 400.0))
        r = traj.sample(t)
        v = math.hypot(r.dx, r.dy)
        if v > 1e-6:
            diff = math.remainder(r.phi - math.atan2(r.dy, r.dx), 2 * math.pi)
            if name == "leaf_tangent":  # drives backward on alternate halves
                diff = math.remainder(diff, math.pi)
            assert abs(diff) < 1e-9, (name, t)


def test_heading_is_continuous_unwrapped():
    for name in ("circle", "thesis_circle", "zigzag", "waypoints", "leaf_tangent"):
        traj = TRAJECTORIES[name]
        prev = traj.sample(0.0).phi
        t = 0.0
        while t < min(traj.duration, 400.0):
            t += 0.01
            phi = traj.sample(t).phi
            assert abs(phi - prev) < 0.05, (name, t)
            prev = phi
    c = Circle(radius=1.0, speed=1.0, laps=3.0)
    assert c.sample(c.duration).phi == pytest.approx(3 * 2 * math.pi + math.pi / 2)


def test_profile_starts_at_rest_and_reaches_cruise():
    p = ArcLengthProfile(length=10.0, speed=0.5, ramp_s=2.0)
    assert p(0.0) == (0.0, 0.0, 0.0)
    s, v, a = p(1e-3)
    assert v < 1e-5 and a < 1e-2
    assert p(2.0)[1] == pytest.approx(0.5)
    assert p(5.0) == (pytest.approx(0.5 + 0.5 * 3.0), 0.5, 0.0)
    assert p.duration == pytest.approx(2.0 + (10.0 - 1.0) / 0.5 + 2.0)
    assert p(p.t_end) == (10.0, 0.0, 0.0)
    assert p(p.t_end - 1e-3)[1] < 1e-5
    # acceleration continuous: no jump at the ramp ends
    for tk in (0.0, 2.0, p.t_cruise_end, p.t_end):
        assert abs(p(tk - 1e-7)[2] - p(tk + 1e-7)[2]) < 1e-5
    # short length: peak speed lowered, ramps kept
    q = ArcLengthProfile(length=0.5, speed=1.0, ramp_s=1.0)
    assert q.peak_speed == pytest.approx(0.5)
    assert q.duration == pytest.approx(2.0)
    assert q(q.t_end)[0] == 0.5


def test_circle_speed_ramp_and_radius():
    c = Circle(radius=2.0, speed=0.3, center=(1.0, 2.0), ramp_s=2.0, laps=1.0)
    r0 = c.sample(0.0)
    assert (r0.x, r0.y) == pytest.approx((3.0, 2.0))
    assert math.hypot(r0.dx, r0.dy) == 0.0 and math.hypot(r0.ddx, r0.ddy) == 0.0
    assert r0.phi == pytest.approx(math.pi / 2)
    for t in [2.0 + 0.37 * k for k in range(100)]:
        if t > c.profile.t_cruise_end:
            break
        r = c.sample(t)
        assert math.hypot(r.x - 1.0, r.y - 2.0) == pytest.approx(2.0, abs=1e-12)
        assert math.hypot(r.dx, r.dy) == pytest.approx(0.3, abs=1e-12)
        assert math.hypot(r.ddx, r.ddy) == pytest.approx(0.3**2 / 2.0, abs=1e-12)
        assert r.dphi == pytest.approx(0.15)
    rend = c.sample(c.duration + 1.0)
    assert (rend.x, rend.y) == pytest.approx((3.0, 2.0))
    assert rend.dx == 0.0 and rend.dy == 0.0
    cw = Circle(radius=1.0, speed=0.5, ccw=False, ramp_s=0.0)
    assert cw.sample(0.1).dphi == pytest.approx(-0.5)


# Tables 5.1-5.4 (thesis 001), reference columns
CIRCLE_X = {6: 3.984779, 7: 3.978088, 8: 3.970185, 9: 3.961072, 10: 3.950753}
CIRCLE_Y = {
    41: 2.57115,
    42: 2.624236,
    43: 2.676522,
    44: 2.727993,
    45: 2.778633,
    46: 2.828427,
    47: 2.877359,
    48: 2.925415,
    49: 2.972579,
    50: 3.018838,
}


def test_thesis_circle_reproduces_tables():
    c = ThesisCircle()
    for t, x in CIRCLE_X.items():
        assert abs(c.sample(float(t)).x - x) <= 1e-6, t
    for t, y in CIRCLE_Y.items():
        assert abs(c.sample(float(t)).y - y) <= 1e-6, t
    r = c.sample(0.0)  # moving already at t = 0, at angle -1 deg (no ramp in the thesis)
    assert math.atan2(r.y, r.x) == pytest.approx(math.radians(-1.0))
    assert math.hypot(r.dx, r.dy) == pytest.approx(4.0 * math.radians(1.0))
    assert c.duration == 360.0


# Tables 5.6-5.9 (thesis 001), reference columns (the thesis truncates its digits)
LEAF_X = {4: 7.97809, 5: 7.96109, 6: 7.93928, 7: 7.91270, 14: 7.59773, 15: 7.53521, 16: 7.46858, 17: 7.39796}
LEAF_Y5 = {21: 3.91880, 22: 3.91841, 23: 3.91900, 24: 3.92063}
LEAF_Y3 = {4: 3.995, 5: 3.991, 6: 3.987, 7: 3.982}


def test_leaf_reproduces_tables():
    leaf = Leaf()
    for t, x in LEAF_X.items():
        assert 0.0 <= leaf.sample(float(t)).x - x < 1e-5, t
    for t, y in LEAF_Y5.items():
        assert 0.0 <= leaf.sample(float(t)).y - y < 1e-5, t
    for t, y in LEAF_Y3.items():
        assert 0.0 <= leaf.sample(float(t)).y - y < 1e-3, t
    # Table 5.10 PD x (no disturbance) from Table 5.6's columns: 0.163 %
    ref = sum(leaf.sample(float(t)).x for t in (4, 5, 6, 7)) / 4
    assert abs(7.96076 - ref) / ref * 100 == pytest.approx(0.163, abs=5e-4)


def test_leaf_shape_tips_and_rest_start():
    leaf = Leaf(t_offset=0.0)
    r0 = leaf.sample(0.0)
    assert (r0.x, r0.y) == pytest.approx((8.0, 4.0))
    assert r0.dx == 0.0 and r0.dy == 0.0
    half = leaf.sample(180.0)
    assert (half.x, half.y) == pytest.approx((-8.0, -4.0), abs=1e-12)
    assert math.hypot(half.dx, half.dy) < 1e-15
    end = leaf.sample(360.0)
    assert (end.x, end.y) == pytest.approx((8.0, 4.0))
    assert leaf.tips == [(8.0, 4.0), (-8.0, -4.0)]
    # travel heading leaves the first tip towards -x and flips by pi at the second
    assert math.cos(leaf.sample(1.0).phi) < -0.9
    before, after = leaf.sample(180.0 - 1e-6).phi, leaf.sample(180.0 + 1e-6).phi
    assert abs(abs(before - after) - math.pi) < 1e-3


def test_zigzag_corners_at_rest():
    z = TRAJECTORIES["zigzag"]
    assert len(z.waypoints) == 6
    assert z.waypoints[0] == (1.0, 1.0)
    times = z.corner_times
    assert len(times) == 6
    for (px, py), tc in zip(z.waypoints, times):
        r = z.sample(tc)
        assert (r.x, r.y) == pytest.approx((px, py), abs=1e-12)
        assert r.dx == 0.0 and r.dy == 0.0 and r.ddx == 0.0 and r.ddy == 0.0
    for k in range(1, 5):  # heading turns by -+2*angle while the position holds
        before = z.sample(times[k]).phi
        during = z.sample(times[k] + 1.0)
        after = z.sample(times[k] + 2.0).phi
        assert (during.x, during.y) == pytest.approx(z.waypoints[k], abs=1e-12)
        assert abs(after - before) == pytest.approx(math.radians(60.0))
        assert during.dx == 0.0 and abs(during.dphi) > 0.0
    # cruise speed reached mid segment, start from rest
    assert math.hypot(z.sample(0.0).dx, z.sample(0.0).dy) == 0.0
    mid = z.sample(times[0] + 2.0)
    assert math.hypot(mid.dx, mid.dy) == pytest.approx(0.5)
    assert z.sample(times[0] + 2.0).phi == pytest.approx(0.4 + math.radians(30.0))
    assert z.duration == pytest.approx(times[-1])


def test_waypoints_initial_turn_and_end():
    w = TRAJECTORIES["waypoints"]
    assert w.sample(0.0).phi == 2.0
    assert w.sample(1.5).phi == pytest.approx(0.0)  # turned to the first segment (+x)
    end = w.sample(w.duration + 5.0)
    assert (end.x, end.y) == (0.3, 0.1)


def test_waypoints_from_rows_validation():
    assert waypoints_from_rows([[0, 0], ["1.5", "2"]]) == [(0.0, 0.0), (1.5, 2.0)]
    cases = [
        ([[0, 0], [1, float("nan")]], "row 1"),
        ([[0, 0], [1, 2, 3]], "row 1"),
        ([[0, 0], [1, 1], [1, 1]], "row 2"),
        ([[0, 0], ["a", 1]], "row 1"),
        ([[0, 0]], "at least 2"),
        ([[0, 0], [float("inf"), 0]], "row 1"),
    ]
    for rows, text in cases:
        with pytest.raises(ValueError, match=text) as exc:
            waypoints_from_rows(rows)
        if "row" in text:
            assert repr(rows[int(text[-1])]) in str(exc.value)


def test_make_trajectory_builds_every_kind():
    src = "scn.toml [trajectory]"
    assert isinstance(make_trajectory({"kind": "circle", "radius": 1.0, "speed": 0.2, "center": [1, 2]}, src), Circle)
    assert isinstance(make_trajectory({"kind": "thesis_circle"}, src), ThesisCircle)
    assert isinstance(make_trajectory({"kind": "leaf", "t_offset": 0.0}, src), Leaf)
    z = make_trajectory(
        {
            "kind": "zigzag",
            "segment_length": 2,
            "angle_deg": 45,
            "n_segments": 3,
            "speed": 0.3,
            "ramp_s": 1,
            "turn_s": 1,
            "start": [0, 0],
        },
        src,
    )
    assert isinstance(z, Zigzag) and len(z.waypoints) == 4
    w = make_trajectory({"kind": "waypoints", "points": [[0, 0], [1, 0], [1, 1]], "speed": 0.2}, src)
    assert isinstance(w, Waypoints)


@pytest.mark.parametrize(
    "spec,field,value",
    [
        ({"kind": "square"}, "kind", "square"),
        ({"kind": "circle", "radius": 1.0, "speed": 0.2, "colour": "red"}, "colour", "red"),
        ({"kind": "circle", "radius": -1.0, "speed": 0.2}, "radius", -1.0),
        ({"kind": "circle", "radius": 1.0, "speed": "fast"}, "speed", "fast"),
        ({"kind": "circle", "radius": 1.0, "speed": 0.2, "center": [1]}, "center", (1,)),
        ({"kind": "circle", "radius": 1.0, "speed": 0.2, "ccw": 1}, "ccw", 1),
        ({"kind": "circle", "speed": 0.2}, "radius", None),
        ({"kind": "leaf", "heading": "sideways"}, "heading", "sideways"),
        ({"kind": "thesis_circle", "ramp_s": float("nan")}, "ramp_s", float("nan")),
        ({"kind": "zigzag", "segment_length": 1, "angle_deg": 90, "n_segments": 2, "speed": 1}, "angle_deg", 90),
        ({"kind": "zigzag", "segment_length": 1, "angle_deg": 30, "n_segments": 2.5, "speed": 1}, "n_segments", 2.5),
    ],
)
def test_make_trajectory_errors(spec, field, value):
    with pytest.raises(ValueError) as exc:
        make_trajectory(spec, "scn.toml")
    msg = str(exc.value)
    assert msg.startswith(f"scn.toml: field {field!r}: bad value {value!r}: "), msg


def test_make_trajectory_bad_waypoint_row():
    with pytest.raises(ValueError) as exc:
        make_trajectory({"kind": "waypoints", "points": [[0, 0], [0, 0]], "speed": 1}, "scn.toml")
    assert str(exc.value).startswith("scn.toml: field 'points': bad value ")
    assert "row 1" in str(exc.value)


def test_sample_is_fast():
    import time

    z = TRAJECTORIES["zigzag"]
    c = TRAJECTORIES["circle"]
    t0 = time.perf_counter()
    for k in range(5000):
        z.sample(k * 1e-3)
        c.sample(k * 1e-3)
    assert (time.perf_counter() - t0) / 10000 < 50e-6
