"""GMR's retargeting method, on the stack GMR runs on (mink 1.3 + daqp, MuJoCo 4.0), as the peer
of `understudy retarget` in docs/BENCHMARKS.md.

GMR itself is not installable from the package registries (not on PyPI, and its per-dataset
IK configuration files ship with neither package), so this follows its published method
(shared/reference/retargeting.md) step by step:

1. its LAFAN1 -> G1 table: robot body <- human joint, position/orientation weights per stage;
2. its scaling: r = 1.75 m / 1.8 m (the BVH height GMR hard-codes), root and other bodies
   p' = s * r * (p - p_root) + s_root * r * p_root with s = 0.9 for legs and torso, 0.75 arms;
3. rest-pose alignment q' = q * rot_offset. GMR's offsets are hand-written per dataset; here each
   is derived from the clip's first frame by turning each body's bone and a body axis across it
   onto the robot's at its zero pose;
4. two damped differential-IK stages (mink.solve_ik, daqp, damping 0.5, FrameTask lm_damping 1),
   warm-started from the previous frame, each iterating while the stacked task error falls by
   more than 1e-3, at most 10 extra solves; joint position limits as constraints, no velocity
   limits (GMR's never act, issues #83 and #138); no ground, contact or self-collision handling.

Input: the keypoints npz of `cargo run --release -p understudy-retarget --example
human_keypoints -- CLIP.bvh OUT.npz` (the same parse, units and axes understudy retargets from).
Output: GMR's pickle (fps, root_pos, root_rot xyzw, dof_pos), which `understudy inspect` reads.

    python benches/gmr_method.py walk4.npz -o walk4_gmr.pkl --xml .deps/robots/unitree_g1/g1.xml

Prints frames/s of the retarget loop (one thread) and the distance of each position-tracked body
to its scaled target (mean, max); `--evaluate OTHER.pkl` measures another retargeter's output of
the same clip. Both are also compared with the human limb by limb: the angle between each thigh,
shin, upper arm, forearm and the spine and the human's (free of scale and placement, so two
retargeters with different targets are measured alike). Only for comparison; understudy never runs Python.
"""

import argparse
import json
import os
import pickle
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import mink  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

# robot body, human keypoint (understudy's canonical name for GMR's LAFAN1 joint), orientation from
# (ankle_roll takes the Toe's orientation), limb direction on both skeletons (None: only heading),
# scale, (pos, rot) weights of stage 1 and of stage 2.
TABLE = [
    ("pelvis", "pelvis", "pelvis", None, 0.9, (0, 10), (100, 5)),
    ("left_hip_yaw_link", "left_hip", "left_hip", ("left_hip", "left_knee"), 0.9, (0, 10), (10, 5)),
    ("left_knee_link", "left_knee", "left_knee", ("left_knee", "left_ankle"), 0.9, (0, 10), (10, 5)),
    ("left_ankle_roll_link", "left_ankle", "left_toe", ("left_ankle", "left_toe"), 0.9, (50, 10), (50, 10)),
    ("right_hip_yaw_link", "right_hip", "right_hip", ("right_hip", "right_knee"), 0.9, (0, 10), (10, 5)),
    ("right_knee_link", "right_knee", "right_knee", ("right_knee", "right_ankle"), 0.9, (0, 10), (10, 5)),
    ("right_ankle_roll_link", "right_ankle", "right_toe", ("right_ankle", "right_toe"), 0.9, (50, 10), (50, 10)),
    ("torso_link", "chest", "chest", None, 0.9, (0, 100), (0, 10)),
    ("left_shoulder_yaw_link", "left_shoulder", "left_shoulder", ("left_shoulder", "left_elbow"), 0.75, (0, 100), (5, 100)),
    ("left_elbow_link", "left_elbow", "left_elbow", ("left_elbow", "left_wrist"), 0.75, (0, 10), (10, 5)),
    ("left_wrist_yaw_link", "left_wrist", "left_wrist", ("left_elbow", "left_wrist"), 0.75, (0, 10), (10, 5)),
    ("right_shoulder_yaw_link", "right_shoulder", "right_shoulder", ("right_shoulder", "right_elbow"), 0.75, (0, 100), (5, 100)),
    ("right_elbow_link", "right_elbow", "right_elbow", ("right_elbow", "right_wrist"), 0.75, (0, 10), (10, 5)),
    ("right_wrist_yaw_link", "right_wrist", "right_wrist", ("right_elbow", "right_wrist"), 0.75, (0, 10), (10, 5)),
]
# Robot bodies whose origins stand for the keypoints that give the robot's limb directions.
ROBOT_POINT = {
    "pelvis": "pelvis",
    "left_hip": "left_hip_yaw_link",
    "left_knee": "left_knee_link",
    "left_ankle": "left_ankle_roll_link",
    "right_hip": "right_hip_yaw_link",
    "right_knee": "right_knee_link",
    "right_ankle": "right_ankle_roll_link",
    "left_shoulder": "left_shoulder_yaw_link",
    "left_elbow": "left_elbow_link",
    "left_wrist": "left_wrist_yaw_link",
    "right_shoulder": "right_shoulder_yaw_link",
    "right_elbow": "right_elbow_link",
    "right_wrist": "right_wrist_yaw_link",
}
# Limbs whose direction is compared with the human's (scale- and placement-free, so any two
# retargeters are measured alike): human keypoints, and the robot bodies at the same joints.
LIMBS = [
    (("left_hip", "left_knee"), ("left_hip_pitch_link", "left_knee_link")),
    (("left_knee", "left_ankle"), ("left_knee_link", "left_ankle_pitch_link")),
    (("right_hip", "right_knee"), ("right_hip_pitch_link", "right_knee_link")),
    (("right_knee", "right_ankle"), ("right_knee_link", "right_ankle_pitch_link")),
    (("left_shoulder", "left_elbow"), ("left_shoulder_pitch_link", "left_elbow_link")),
    (("left_elbow", "left_wrist"), ("left_elbow_link", "left_wrist_roll_link")),
    (("right_shoulder", "right_elbow"), ("right_shoulder_pitch_link", "right_elbow_link")),
    (("right_elbow", "right_wrist"), ("right_elbow_link", "right_wrist_roll_link")),
    (("pelvis", "neck"), ("pelvis", "torso_link")),
]
GMR_BVH_HEIGHT_M = 1.75
GMR_ROBOT_HEIGHT_M = 1.8
DAMPING = 0.5
LM_DAMPING = 1.0
MIN_ERROR_DROP = 1e-3
MAX_EXTRA_ITERATIONS = 10


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_inv(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def frame(primary, secondary):
    """Rotation matrix whose columns are primary, secondary made orthogonal to it, and their cross."""
    x = primary / np.linalg.norm(primary)
    y = secondary - np.dot(secondary, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def mat_to_quat(m):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, m.flatten())
    return q


def rest_offsets(keys, clip, model):
    """rot_offset per table row, from the clip's first frame against the robot's zero pose.

    Each body gets a direction pair on both skeletons: its bone (pelvis and torso: up the spine)
    and a body axis across it (left-right for the trunk, legs and feet, whose bend axis it is;
    forward for the arms, which a T-pose lays along left-right). The rotation taking the human's
    pair onto the robot's is `align`; on the first frame the target then equals the robot's zero
    pose turned back by it: R_h(0) * offset = align^-1 * R_robot.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    body = lambda name: model.body(name).id  # noqa: E731
    robot = {k: data.xpos[body(b)].copy() for k, b in ROBOT_POINT.items()}
    human = {k: clip["positions"][0, i] for i, k in enumerate(keys)}
    human_up = human["chest"] - human["pelvis"]
    human_left = human["left_hip"] - human["right_hip"]
    human_forward = np.cross(human_left, human_up)
    robot_up, robot_left, robot_forward = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    offsets = []
    for robot_body, _, rot_key, limb, *_ in TABLE:
        if limb is None:
            if robot_body == "pelvis":
                pair_h, pair_r = (human_up, human_left), (robot_up, robot_left)
            else:
                shoulders_h = human["left_shoulder"] - human["right_shoulder"]
                pair_h = (human["neck"] - human["chest"], shoulders_h)
                pair_r = (robot_up, robot_left)
        else:
            bone_h = human[limb[1]] - human[limb[0]]
            if limb[1].endswith("toe"):
                bone_r = mujoco_rotate(data.xquat[body(robot_body)], np.array([1.0, 0.0, 0.0]))
            else:
                bone_r = robot[limb[1]] - robot[limb[0]]
            across = (human_forward, robot_forward) if "shoulder" in limb[0] or "elbow" in limb[0] else (human_left, robot_left)
            pair_h, pair_r = (bone_h, across[0]), (bone_r, across[1])
        align = mat_to_quat(frame(*pair_r) @ frame(*pair_h).T)
        human_first = clip["quats"][0, keys.index(rot_key)]
        offsets.append(quat_mul(quat_mul(quat_inv(human_first), quat_inv(align)), data.xquat[body(robot_body)]))
    return offsets


def mujoco_rotate(q, v):
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, q)
    return out


def main():
    p = argparse.ArgumentParser()
    p.add_argument("keypoints")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--xml", default=".deps/robots/unitree_g1/g1.xml")
    p.add_argument("--json", action="store_true")
    p.add_argument("--evaluate", metavar="OTHER.pkl",
                   help="also measure another retargeter's output of the same clip (GMR's pickle, e.g. from "
                        "`understudy retarget CLIP.bvh -o OUT.pkl`) against these targets")
    a = p.parse_args()

    clip = dict(np.load(a.keypoints))
    keys = [str(k) for k in clip["keypoints"]]
    index = {k: i for i, k in enumerate(keys)}
    fps = float(clip["fps"][0])
    positions, quats = clip["positions"], clip["quats"]
    frames = positions.shape[0]

    model = mujoco.MjModel.from_xml_path(a.xml)
    offsets = rest_offsets(keys, clip, model)
    configuration = mink.Configuration(model)
    stages = []
    for stage in (5, 6):
        stages.append([
            mink.FrameTask(row[0], "body", position_cost=row[stage][0], orientation_cost=row[stage][1], lm_damping=LM_DAMPING)
            for row in TABLE
        ])
    limits = [mink.ConfigurationLimit(model)]
    ratio = GMR_BVH_HEIGHT_M / GMR_ROBOT_HEIGHT_M
    dt = model.opt.timestep

    def targets_at(t):
        root = positions[t, index["pelvis"]]
        root_scaled = 0.9 * ratio * root
        out = []
        for (robot_body, pos_key, rot_key, _, scale, *_), offset in zip(TABLE, offsets):
            pos = scale * ratio * (positions[t, index[pos_key]] - root) + root_scaled
            rot = quat_mul(quats[t, index[rot_key]], offset)
            out.append((pos, rot / np.linalg.norm(rot)))
        return out

    def error(tasks):
        return np.linalg.norm(np.concatenate([task.compute_error(configuration) for task in tasks]))

    # Frame 0 starts from the default pose under the first target's root.
    qpos = model.qpos0.copy()
    first = targets_at(0)
    qpos[0:3] = first[0][0]
    qpos[3:7] = first[0][1]
    configuration.update(qpos)

    def solve(tasks):
        velocity = mink.solve_ik(configuration, tasks, dt, "daqp", DAMPING, limits)
        configuration.integrate_inplace(velocity, dt)
        return error(tasks)

    qpos_per_frame = []
    solves = 0
    start = time.perf_counter()
    for t in range(frames):
        for tasks in stages:
            for task, (pos, rot) in zip(tasks, targets_at(t)):
                task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(rot), pos))
            current, following = error(tasks), solve(tasks)
            solves += 1
            extra = 0
            while current - following > MIN_ERROR_DROP and extra < MAX_EXTRA_ITERATIONS:
                current, following = following, solve(tasks)
                solves += 1
                extra += 1
        qpos_per_frame.append(configuration.data.qpos.copy())
    seconds = time.perf_counter() - start
    q = np.array(qpos_per_frame)
    root_pos, root_rot, dof_pos = q[:, 0:3], q[:, [4, 5, 6, 3]], q[:, 7:]

    with open(a.output + ".tmp", "wb") as f:
        pickle.dump({
            "fps": int(round(fps)),
            "root_pos": root_pos,
            "root_rot": root_rot,
            "dof_pos": dof_pos,
            "local_body_pos": None,
            "link_body_list": None,
        }, f)
    os.replace(a.output + ".tmp", a.output)
    position_rows = [i for i, row in enumerate(TABLE) if row[6][0] > 0]

    def replay(motion):
        """Body positions (frames x bodies x 3) and the torso's up axis of a GMR-pickle motion."""
        data = mujoco.MjData(model)
        xpos = np.zeros((frames, model.nbody, 3))
        torso_up = np.zeros((frames, 3))
        torso = model.body("torso_link").id
        for t in range(frames):
            x, y, z, w = motion["root_rot"][t]
            data.qpos[:] = np.concatenate([motion["root_pos"][t], [w, x, y, z], motion["dof_pos"][t]])
            mujoco.mj_kinematics(model, data)
            xpos[t] = data.xpos
            torso_up[t] = data.xmat[torso].reshape(3, 3)[:, 2]
        return xpos, torso_up

    def limb_summary(xpos, torso_up):
        """Degrees between each robot limb and the human's (the torso: its z axis, up the spine)."""
        angles = np.zeros((frames, len(LIMBS)))
        for j, ((h0, h1), (r0, r1)) in enumerate(LIMBS):
            human = positions[:, index[h1]] - positions[:, index[h0]]
            robot = torso_up if r1 == "torso_link" else xpos[:, model.body(r1).id] - xpos[:, model.body(r0).id]
            cos = np.sum(human * robot, axis=1) / (np.linalg.norm(human, axis=1) * np.linalg.norm(robot, axis=1))
            angles[:, j] = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return {
            "limb_angle_mean_deg": float(angles.mean()),
            "limb_angle_p95_deg": float(np.percentile(angles, 95)),
            "per_limb_mean_deg": {f"{h0}-{h1}": float(angles[:, j].mean()) for j, ((h0, h1), _) in enumerate(LIMBS)},
        }

    own = {"root_pos": root_pos, "root_rot": root_rot, "dof_pos": dof_pos}
    xpos, torso_up = replay(own)
    body_ids = [model.body(row[0]).id for row in TABLE]
    body_errors = np.array([
        [np.linalg.norm(xpos[t, body_ids[i]] - pos) for i, (pos, _) in enumerate(targets_at(t))]
        for t in range(frames)
    ])

    def summary(errors):
        tracked = errors[:, position_rows]
        return {
            "body_error_mean_m": float(tracked.mean()),
            "body_error_max_m": float(tracked.max()),
            "per_body_mean_m": {TABLE[i][0]: float(errors[:, i].mean()) for i in position_rows},
        }

    report = {
        "frames": frames,
        "frames_per_sec": frames / seconds,
        "solves_per_frame": solves / frames,
        **summary(body_errors),
        **limb_summary(xpos, torso_up),
    }
    if a.evaluate:
        with open(a.evaluate, "rb") as f:
            other = pickle.load(f)
        if len(other["dof_pos"]) != frames:
            raise SystemExit(f"{a.evaluate}: {len(other['dof_pos'])} frames, expected {frames} (write it at the clip's rate)")
        report["other"] = {"file": a.evaluate, **limb_summary(*replay(other))}
    if a.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{a.keypoints}: {frames} frames, {report['frames_per_sec']:.0f} frames/s, "
              f"{report['solves_per_frame']:.1f} QP solves/frame, body error {report['body_error_mean_m']:.3f} m mean, "
              f"{report['body_error_max_m']:.3f} m max; limbs {report['limb_angle_mean_deg']:.1f} deg off the human's "
              f"(mean; p95 {report['limb_angle_p95_deg']:.1f})")
        if "other" in report:
            o = report["other"]
            print(f"{o['file']}: limbs {o['limb_angle_mean_deg']:.1f} deg off the human's (mean; "
                  f"p95 {o['limb_angle_p95_deg']:.1f})")


if __name__ == "__main__":
    main()
