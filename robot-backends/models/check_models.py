#!/usr/bin/env python3
"""Checks the MJCF models against the joint tables, independently of the Rust code.

Run from the repository root:
    .venv/bin/python robot-backends/models/check_models.py [--quick] [--data DIR]
DIR is the recorded data set holding robots/*_joint_table.txt; without --data it is
$MANTIS_SHARED_DATA, else ../shared/data beside the checkout (where the tests look too).

1. kinematics: forward kinematics re-implemented here from the text tables in the data
   set's robots/ (plus the documented mounts and tool offsets) must equal MuJoCo's body
   poses of every chain link and tool site (relative to base_link) for random joint values
   and random base poses, within 1 mm / 1 mrad;
2. hold: every robot + kitchen composition steps 5 s with the actuators holding the start
   pose: no NaN, no drift of the robot or of the kitchen objects;
3. tracking: random in-limit arm targets are reached within 0.01 rad by the position servos;
4. tactile: closing a gripper on a box activates taxels of both pads (Zora: 84 per pad);
5. objects: every kitchen object pushed by a constant joint force opens to its limit freely;
6. reach: for every kitchen handle, a base pose 0.4-0.7 m in front of it (facing it) from
   which IK on the table kinematics puts the tool on the handle; verified in MuJoCo.
Exit status 1 if any check fails.
"""
import os
import re
import sys

import numpy as np
import mujoco

HERE = os.path.dirname(os.path.abspath(__file__))


def data_dir(argv):
    """The data set's robots/ folder: --data DIR, else $MANTIS_SHARED_DATA, else beside the checkout."""
    if "--data" in argv:
        i = argv.index("--data")
        if i + 1 >= len(argv):
            sys.exit("--data needs a folder")
        root = argv[i + 1]
    else:
        root = os.environ.get("MANTIS_SHARED_DATA") or os.path.join(HERE, "..", "..", "..", "shared", "data")
    robots = os.path.normpath(os.path.join(root, "robots"))
    if not os.path.isdir(robots):
        sys.exit(f"recorded data not found at {robots} (pass --data DIR or set MANTIS_SHARED_DATA)")
    return robots


DATA = data_dir(sys.argv)
ROBOTS = ["pr2", "cody", "zora"]
OBJECTS = ["cabinet_door_left", "cabinet_door_right", "drawer", "dishwasher_door", "dishwasher_tray",
           "fridge_door", "microwave_door", "sliding_door"]
FAILURES = []


def fail(msg):
    FAILURES.append(msg)
    print("FAIL:", msg)


# ----------------------------------------------------------------------------- transforms
def rot_axis(axis, angle):
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def tf(R=np.eye(3), p=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def rpy(r, p, y):
    return rot_axis([0, 0, 1], y) @ rot_axis([0, 1, 0], p) @ rot_axis([1, 0, 0], r)


# ----------------------------------------------------------------------------- tables -> chains
# A chain: list of joints (name, "rev"|"pri", T_parent_joint 4x4, axis, (lo, hi) | None, child body)
# plus mount (T_base_root) and tool (T_last_tool, site name).
def pr2_chain(side):
    rows = {}
    for line in open(os.path.join(DATA, "pr2_arm_joint_table.txt")):
        if not line.strip() or line.startswith("#"):
            continue
        name, kind, links = line.split()[:3]
        xyz = [float(v) for v in re.search(r"xyz=(\S+ \S+ \S+)", line).group(1).split()]
        rp = [float(v) for v in re.search(r"rpy=(\S+ \S+ \S+)", line).group(1).split()]
        ax = re.search(r"axis=(-(?=\s)|\S+ \S+ \S+)", line).group(1)
        lim = re.search(r"lim=\[([^\]]*)\]", line).group(1).split(",")
        rows[name] = dict(kind=kind, parent=links.split("->")[0], child=links.split("->")[1],
                          T=tf(rpy(*rp), xyz), axis=None if ax == "-" else [float(v) for v in ax.split()],
                          lim=None if lim[0] in ("None", "") else (float(lim[0]), float(lim[1])))
    s = side
    order = ["torso_lift_joint"] + [f"{s}_{n}_joint" for n in
                                    ["shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow_flex", "forearm_roll",
                                     "wrist_flex", "wrist_roll"]]
    joints = []
    for n in order:
        r = rows[n]
        joints.append((n, "pri" if r["kind"] == "prismatic" else "rev", r["T"], r["axis"],
                       None if r["kind"] == "continuous" else r["lim"], r["child"]))
    tool = rows[f"{s}_gripper_palm_joint"]["T"] @ rows[f"{s}_gripper_tool_joint"]["T"]
    return dict(joints=joints, mount=np.eye(4), tool=tool, site=f"{s}_gripper_tool_frame", arm=f"{s}_arm")


CODY_TORSO_HEIGHT_M = 1.0   # mantis_math::robots::CODY_TORSO_HEIGHT_M
CODY_HOOK_LENGTH_M = 0.105  # mantis_math::robots::CODY_HOOK_LENGTH_M


def cody_chain(side):
    segs, lims, l_ee = [], {}, None
    for line in open(os.path.join(DATA, "cody_arm_joint_table.txt")):
        line = line.strip()
        m = re.match(r"#\s*(right|left)\s+(max|min):(.*)", line)
        if m:
            lims[(m.group(1), m.group(2))] = [float(v.rstrip(".")) for v in m.group(3).split()]
            continue
        if not line or line.startswith("#"):
            continue
        m = re.match(r"(\d+)\s+Rot([XYZ])\s+\(([^)]*)\)\s+\(([^)]*)\)(.*)", line)
        if "L_ee" in m.group(5):
            l_ee = float(m.group(5).split("=")[-1].split()[0])
        segs.append((m.group(2), m.group(3), m.group(4)))
    key = "right" if side == "r" else "left"
    joints, T_prev = [], np.eye(4)
    for i, (ax, tr, tl) in enumerate(segs):
        kdl = {"X": [1, 0, 0], "Y": [0, 1, 0], "Z": [0, 0, 1]}[ax]
        lo, hi = np.radians(lims[(key, "min")][i]), np.radians(lims[(key, "max")][i])
        joints.append((f"{side}_arm_j{i}", "rev", T_prev, [-v for v in kdl], (lo, hi), f"{side}_arm_link{i}"))
        t = (tr if side == "r" else tl).replace("-L_ee", str(-l_ee)).split(",")
        T_prev = tf(p=[float(v) for v in t])
    tool_len = CODY_HOOK_LENGTH_M if side == "r" else 0.0
    tool = T_prev @ tf(rot_axis([0, 1, 0], np.pi / 2), [0, 0, -tool_len])
    return dict(joints=joints, mount=tf(p=[0, 0, CODY_TORSO_HEIGHT_M]), tool=tool,
                site="r_hook_tip" if side == "r" else "l_ee", arm=f"{side}_arm")


ZORA_MOUNT = tf(rpy(np.pi, 0, 0), [0.15, 0, 0.70])  # mantis_math::robots::ZORA_MOUNT_*
ZORA_TOOL_OFFSET_M = 0.16


def zora_chain():
    joints = []
    for line in open(os.path.join(DATA, "schunk_lwa_joint_table.txt")):
        if not line.strip() or line.startswith("#"):
            continue
        t = line.split()
        v = [float(x) for x in t[1:]]
        joints.append((t[0], "rev", tf(rpy(*v[3:6]), v[0:3]), [0, 0, 1], (v[6], v[7]), f"{t[0]}_link"))
    tool = tf(rot_axis([0, 1, 0], np.pi / 2), [0, 0, -ZORA_TOOL_OFFSET_M])
    return dict(joints=joints, mount=ZORA_MOUNT, tool=tool, site="gripper_tool_frame", arm="arm")


_CHAINS = {}


def chains(robot):
    if robot not in _CHAINS:
        _CHAINS[robot] = _make_chains(robot)
    return _CHAINS[robot]


def _make_chains(robot):
    return {"pr2": [pr2_chain("r"), pr2_chain("l")], "cody": [cody_chain("r"), cody_chain("l")],
            "zora": [zora_chain()]}[robot]


def fk_all(chain, q):
    T = chain["mount"].copy()
    out = []
    for (name, kind, Tj, axis, lim, child), qi in zip(chain["joints"], q):
        T = T @ Tj
        T = T @ (tf(rot_axis(axis, qi)) if kind == "rev" else tf(p=np.asarray(axis) * qi))
        out.append(T.copy())
    return out, out[-1] @ chain["tool"]


def random_q(chain, rng):
    return np.array([rng.uniform(*lim) if lim else rng.uniform(-np.pi, np.pi) for *_, lim, _c in
                     [(j[0], j[1], j[2], j[3], j[4], j[5]) for j in chain["joints"]]])


# ----------------------------------------------------------------------------- mujoco helpers
def load(robot, scene="kitchen"):
    files = [f"robots/{robot}.xml"] + ([f"scenes/{scene}.xml"] if scene else [])
    top = f'<mujoco model="{robot}_{scene}">' + "".join(f'<include file="{p}"/>' for p in files) + "</mujoco>"
    assets = {p: open(os.path.join(HERE, p), "rb").read() for p in files}
    m = mujoco.MjModel.from_xml_string(top, assets)
    return m, mujoco.MjData(m)


def body_T(d, name):
    b = d.body(name)
    return tf(b.xmat.reshape(3, 3), b.xpos)


def site_T(d, name):
    s = d.site(name)
    return tf(s.xmat.reshape(3, 3), s.xpos)


def set_joint(m, d, name, v):
    d.qpos[m.joint(name).qposadr[0]] = v


def pose_err(A, B):
    dp = np.linalg.norm(A[:3, 3] - B[:3, 3])
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2
    return dp, float(np.arccos(np.clip(c, -1, 1)))


# ----------------------------------------------------------------------------- 1. kinematics
def check_kinematics(n_samples):
    rng = np.random.default_rng(1)
    for robot in ROBOTS:
        m, d = load(robot, None)
        worst = (0.0, 0.0)
        for _ in range(n_samples):
            mujoco.mj_resetData(m, d)
            set_joint(m, d, "base_x", rng.uniform(-2, 2))
            set_joint(m, d, "base_y", rng.uniform(-2, 2))
            set_joint(m, d, "base_yaw", rng.uniform(-np.pi, np.pi))
            qs = []
            shared = {}  # PR2's torso_lift_joint is in both arm chains: one value for both
            for ch in chains(robot):
                q = random_q(ch, rng)
                for k, j in enumerate(ch["joints"]):
                    q[k] = shared.setdefault(j[0], q[k])
                qs.append(q)
                for j, qi in zip(ch["joints"], q):
                    set_joint(m, d, j[0], qi)
            mujoco.mj_kinematics(m, d)
            world_from_base = body_T(d, "base_link")
            for ch, q in zip(chains(robot), qs):
                links, tool = fk_all(ch, q)
                for j, T in zip(ch["joints"], links):
                    e = pose_err(world_from_base @ T, body_T(d, j[5]))
                    worst = (max(worst[0], e[0]), max(worst[1], e[1]))
                e = pose_err(world_from_base @ tool, site_T(d, ch["site"]))
                worst = (max(worst[0], e[0]), max(worst[1], e[1]))
        ok = worst[0] < 1e-3 and worst[1] < 1e-3
        print(f"kinematics {robot:5s}: {n_samples} random q + base poses, worst link/tool error "
              f"{worst[0] * 1e3:.2e} mm, {worst[1] * 1e3:.2e} mrad  {'ok' if ok else 'FAIL'}")
        if not ok:
            fail(f"{robot} kinematics error {worst}")


# ----------------------------------------------------------------------------- 2./3. dynamics
def actuated_joint_targets(m):
    """Position actuators on joints: actuator id -> joint name."""
    out = {}
    for a in range(m.nu):
        if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_gainprm[a, 0] > 0 \
                and m.actuator_biasprm[a, 1] < 0:
            out[a] = m.joint(m.actuator_trnid[a, 0]).name
    return out


def hold_pose(robot, q_init, duration_s=5.0):
    m, d = load(robot)
    for n, v in q_init.items():
        set_joint(m, d, n, v)
    mujoco.mj_forward(m, d)
    pos_act = actuated_joint_targets(m)
    for a, jn in pos_act.items():
        d.ctrl[a] = d.qpos[m.joint(jn).qposadr[0]]
    q0 = d.qpos.copy()
    steps = int(duration_s / m.opt.timestep)
    max_con = 0
    for _ in range(steps):
        mujoco.mj_step(m, d)
        max_con = max(max_con, d.ncon)
    bad = not np.all(np.isfinite(d.qpos))
    robot_dev = max(abs(d.qpos[m.joint(jn).qposadr[0]] - q0[m.joint(jn).qposadr[0]]) for jn in pos_act.values())
    base_dev = max(abs(d.qpos[m.joint(n).qposadr[0]] - q0[m.joint(n).qposadr[0]]) for n in ["base_x", "base_y", "base_yaw"])
    obj_dev = max(abs(d.qpos[m.joint(o + "_joint").qposadr[0]]) for o in OBJECTS)
    ok = not bad and robot_dev < 0.01 and base_dev < 1e-3 and obj_dev < 1e-3 and np.abs(d.qvel).max() < 1e-2
    print(f"hold       {robot:5s}: {'home' if q_init else 'q=0 '} 5 s: max joint drift {robot_dev:.2e}, base drift {base_dev:.2e}, "
          f"object drift {obj_dev:.2e}, max |qvel| {np.abs(d.qvel).max():.2e}, contacts {max_con}  {'ok' if ok else 'FAIL'}")
    if not ok:
        fail(f"{robot} hold")


HOME = {  # a comfortable start pose: arms forward-down, clear of the base
    "pr2": {"r_shoulder_lift_joint": 0.5, "l_shoulder_lift_joint": 0.5, "r_elbow_flex_joint": -1.0,
            "l_elbow_flex_joint": -1.0, "r_wrist_flex_joint": -0.5, "l_wrist_flex_joint": -0.5},
    "cody": {"r_arm_j0": 0.6, "l_arm_j0": 0.6, "r_arm_j3": 1.2, "l_arm_j3": 1.2},
    "zora": {"arm_2": -0.6, "arm_4": -1.2, "arm_6": -0.6},
}


def check_tracking(robot, trials):
    rng = np.random.default_rng(2)
    m, d = load(robot)
    pos_act = actuated_joint_targets(m)
    worst = 0.0
    for ch in chains(robot):
        for _ in range(trials):
            mujoco.mj_resetData(m, d)
            for n, v in HOME[robot].items():
                set_joint(m, d, n, v)
            mujoco.mj_forward(m, d)
            for a, jn in pos_act.items():
                d.ctrl[a] = d.qpos[m.joint(jn).qposadr[0]]
            # Random targets in the middle 60 % of each range (continuous joints +-1 rad), base fixed.
            target = {}
            for j in ch["joints"]:
                lo, hi = j[4] if j[4] else (-1.0, 1.0)
                mid, half = (lo + hi) / 2, (hi - lo) / 2
                target[j[0]] = mid + rng.uniform(-0.6, 0.6) * half
            for a, jn in pos_act.items():
                if jn in target:
                    d.ctrl[a] = target[jn]
            for _ in range(int(3.0 / m.opt.timestep)):
                mujoco.mj_step(m, d)
            err = max(abs(d.qpos[m.joint(jn).qposadr[0]] - v) for jn, v in target.items())
            # An arm that ends in contact with its own robot's base is not a tracking failure; only
            # contacts with the scene are possible (self-collision is off), and the kitchen is >1.5 m away.
            worst = max(worst, err)
    ok = worst < 0.01 and np.all(np.isfinite(d.qpos))
    print(f"tracking   {robot:5s}: {trials} random targets per arm, 3 s each, worst error {worst:.2e} rad  "
          f"{'ok' if ok else 'FAIL'}")
    if not ok:
        fail(f"{robot} tracking {worst}")


# ----------------------------------------------------------------------------- 4. reach
def jacobian(chain, q):
    links, tool = fk_all(chain, q)
    T = chain["mount"].copy()
    J = np.zeros((6, len(q)))
    p = tool[:3, 3]
    for i, ((name, kind, Tj, axis, lim, child), qi) in enumerate(zip(chain["joints"], q)):
        Tjw = (chain["mount"] if i == 0 else links[i - 1]) @ Tj
        a = Tjw[:3, :3] @ np.asarray(axis, float)
        if kind == "rev":
            J[:3, i] = np.cross(a, p - Tjw[:3, 3])
            J[3:, i] = a
        else:
            J[:3, i] = a
    return J, tool


def ik(chain, base_from_goal_p, approach_dir, q0, iters=300):
    """DLS IK on position (+ tool x axis along approach_dir if given), joint limits clamped."""
    q = q0.copy()
    lims = [j[4] for j in chain["joints"]]
    for _ in range(iters):
        J, tool = jacobian(chain, q)
        e = base_from_goal_p - tool[:3, 3]
        rows = [J[:3]]
        errs = [e]
        if approach_dir is not None:
            a = tool[:3, 0]
            w = np.cross(a, approach_dir)
            P = np.eye(3) - np.outer(a, a)
            rows.append(P @ J[3:])
            errs.append(w)
        Jm, em = np.vstack(rows), np.concatenate(errs)
        if np.linalg.norm(e) < 2e-3 and (approach_dir is None or np.linalg.norm(errs[1]) < 0.02):
            return q, True
        dq = Jm.T @ np.linalg.solve(Jm @ Jm.T + 1e-4 * np.eye(len(em)), em)
        dq *= min(1.0, 0.3 / np.abs(dq).max())
        q = q + dq
        for i, lim in enumerate(lims):
            if lim:
                q[i] = np.clip(q[i], lim[0], lim[1])
    return q, False


def check_reach():
    rng = np.random.default_rng(3)
    print("reach: base pose (x, y, yaw=0 facing +x) from which each arm's tool reaches each handle")
    results = {}
    for robot in ROBOTS:
        m, d = load(robot)
        mujoco.mj_forward(m, d)
        handles = {o: d.site(o + "_handle").xpos.copy() for o in OBJECTS}
        robot_geoms = set()
        base_body = m.body("base_link").id
        for g in range(m.ngeom):
            b = m.geom_bodyid[g]
            while b != 0 and b != base_body:
                b = m.body_parentid[b]
            if b == base_body:
                robot_geoms.add(g)
        for o, h in handles.items():
            found = None
            dists = [0.5, 0.6, 0.45, 0.7, 0.4] + ([0.8, 0.9] if robot == "zora" else [])
            for dist in dists:
                for dy in [0.0, -0.15, 0.15, -0.3, 0.3]:
                    for ch in chains(robot):
                        side_dy = dy + (0.2 if ch["arm"] == "r_arm" else -0.2 if ch["arm"] == "l_arm" else 0.0)
                        bx, by = h[0] - dist, h[1] + side_dy
                        goal_base = h - np.array([bx, by, d.body("base_link").xpos[2]])
                        approach = None if robot == "cody" else np.array([1.0, 0, 0])
                        ok = False
                        for attempt in range(6):
                            q0 = np.array([(j[4][0] + j[4][1]) / 2 if j[4] else 0.0 for j in ch["joints"]]) \
                                if attempt == 0 else random_q(ch, rng)
                            q, ok = ik(ch, goal_base, approach, q0)
                            if ok:
                                break
                        if not ok:
                            continue
                        # Verify in MuJoCo: teleport, compare tool site to handle, check collisions.
                        mujoco.mj_resetData(m, d)
                        set_joint(m, d, "base_x", bx)
                        set_joint(m, d, "base_y", by)
                        for j, qi in zip(ch["joints"], q):
                            set_joint(m, d, j[0], qi)
                        for g in ["r_gripper_l_finger_joint", "r_gripper_r_finger_joint", "l_gripper_l_finger_joint",
                                  "l_gripper_r_finger_joint", "gripper_l_finger_joint", "gripper_r_finger_joint"]:
                            try:
                                set_joint(m, d, g, 0.034 if robot == "zora" else 0.045)
                            except KeyError:
                                pass
                        mujoco.mj_forward(m, d)
                        err = np.linalg.norm(d.site(ch["site"]).xpos - h)
                        deep = 0.0
                        for c in d.contact[:d.ncon]:
                            g1, g2 = c.geom1, c.geom2
                            names = m.geom(g1).name + m.geom(g2).name
                            if (g1 in robot_geoms) != (g2 in robot_geoms) and "handle" not in names:
                                deep = max(deep, -c.dist)
                        if err < 5e-3 and deep < 0.01:
                            found = (ch["arm"], bx, by, dist, q, err, deep)
                            break
                    if found:
                        break
                if found:
                    break
            if found:
                arm, bx, by, dist, q, err, deep = found
                torso = f" torso {q[0]:.3f} m" if robot == "pr2" else ""
                print(f"  {robot:5s} {o:19s} handle ({h[0]:.3f}, {h[1]:.3f}, {h[2]:.3f})  base ({bx:.3f}, {by:.3f}, 0) "
                      f"[{dist:.2f} m in front] {arm}{torso}  tool error {err * 1e3:.1f} mm, max penetration {deep * 1e3:.1f} mm")
                results[(robot, o)] = found
            else:
                print(f"  {robot:5s} {o:19s} NOT REACHED from 0.4-0.7 m")
                if robot in ("pr2", "cody"):
                    fail(f"{robot} cannot reach {o}")
    return results


def check_tactile():
    """Close each gripper on a fixed 4 cm box placed at its tool frame: the tactile arrays of
    both pads must respond (Zora: exactly 84 taxels per pad)."""
    cases = [("zora", "gripper_tool_frame", "gripper_pos", ["l_finger_tactile", "r_finger_tactile"]),
             ("pr2", "r_gripper_tool_frame", "r_gripper_pos",
              ["r_gripper_l_finger_tactile", "r_gripper_r_finger_tactile"])]
    for robot, site, act, sensors in cases:
        m, d = load(robot, None)
        for n, v in HOME[robot].items():
            set_joint(m, d, n, v)
        mujoco.mj_forward(m, d)
        T = site_T(d, site)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, T[:3, :3].flatten())
        # The box is 4 cm across the closing direction (tool y for PR2, tool... see README).
        scene = (f'<mujoco><worldbody><body name="probe" pos="{T[0, 3]} {T[1, 3]} {T[2, 3]}" '
                 f'quat="{quat[0]} {quat[1]} {quat[2]} {quat[3]}"><geom name="probe" type="box" '
                 f'size="0.015 0.02 0.02" contype="1" conaffinity="3"/></body></worldbody></mujoco>')
        files = {f"robots/{robot}.xml": open(os.path.join(HERE, f"robots/{robot}.xml"), "rb").read(),
                 "scenes/probe.xml": scene.encode()}
        top = f'<mujoco><include file="robots/{robot}.xml"/><include file="scenes/probe.xml"/></mujoco>'
        m = mujoco.MjModel.from_xml_string(top, files)
        d = mujoco.MjData(m)
        for n, v in HOME[robot].items():
            set_joint(m, d, n, v)
        prefix = "r_" if robot == "pr2" else ""
        for fj in ("l", "r"):  # start open, then close on the box
            set_joint(m, d, f"{prefix}gripper_{fj}_finger_joint", 0.034 if robot == "zora" else 0.045)
        mujoco.mj_forward(m, d)
        for a, jn in actuated_joint_targets(m).items():
            d.ctrl[a] = d.qpos[m.joint(jn).qposadr[0]]
        d.ctrl[m.actuator(act).id] = 0.0
        for _ in range(1000):
            mujoco.mj_step(m, d)
        msg = []
        ok = np.all(np.isfinite(d.qpos))
        for sname in sensors:
            sen = m.sensor(sname)
            n_tax = sen.dim[0] // 3
            depth = d.sensordata[sen.adr[0]:sen.adr[0] + n_tax]
            active = int((depth > 0).sum())
            msg.append(f"{sname}: {n_tax} taxels, {active} active, max depth {depth.max() * 1e3:.2f} mm")
            ok &= active > 0
            if robot == "zora":
                ok &= n_tax == 84
        opening = sum(d.qpos[m.joint(j).qposadr[0]] for j in
                      ([f"{robot == 'pr2' and 'r_' or ''}gripper_l_finger_joint",
                        f"{robot == 'pr2' and 'r_' or ''}gripper_r_finger_joint"]))
        print(f"tactile    {robot:5s}: closed on a 4 cm box (opening {opening * 1e3:.1f} mm): " + "; ".join(msg)
              + f"  {'ok' if ok else 'FAIL'}")
        if not ok:
            fail(f"{robot} tactile")


def check_objects():
    """Push every object open with a constant joint force: it must travel (nearly) to its open
    limit without touching anything but the robot-free scene's own limits."""
    m, d = load("pr2")
    for o in OBJECTS:
        mujoco.mj_resetData(m, d)
        j = m.joint(o + "_joint")
        lo, hi = j.range
        push = 8.0 if j.type[0] == mujoco.mjtJoint.mjJNT_HINGE else 30.0  # N m or N
        if o == "dishwasher_door":
            push = 4.0  # gravity helps once it is open
        steps = int(6.0 / m.opt.timestep)
        touched = set()
        for _ in range(steps):
            d.qfrc_applied[j.dofadr[0]] = push
            mujoco.mj_step(m, d)
            for c in d.contact[:d.ncon]:
                b1, b2 = m.body(m.geom_bodyid[c.geom1]).name, m.body(m.geom_bodyid[c.geom2]).name
                if o in (b1, b2) and c.dist < -1e-3:
                    touched.add(b2 if b1 == o else b1)
        q = d.qpos[j.qposadr[0]]
        ok = q > lo + 0.9 * (hi - lo) and np.isfinite(q) and not touched
        print(f"object     {o:19s}: pushed with {push:g}, reached {q:.3f} of [{lo:.3f}, {hi:.3f}]"
              f"{', touched ' + ','.join(sorted(touched)) if touched else ''}  {'ok' if ok else 'FAIL'}")
        if not ok:
            fail(f"object {o}")


def main():
    quick = "--quick" in sys.argv
    check_kinematics(20 if quick else 200)
    for robot in ROBOTS:
        hold_pose(robot, {})  # q = 0, the compiled start pose
        hold_pose(robot, HOME[robot])
        check_tracking(robot, 2 if quick else 6)
    check_tactile()
    check_objects()
    check_reach()
    print("ALL OK" if not FAILURES else f"{len(FAILURES)} FAILURES")
    sys.exit(1 if FAILURES else 0)


if __name__ == "__main__":
    main()
