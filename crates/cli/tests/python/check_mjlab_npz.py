"""Checks an npz understudy wrote against the BeyondMimic/mjlab motion layout, independently.

argv: npz path, Menagerie scene.xml. Prints one line `ok <max body position error>` or raises.
The body positions are recomputed with the Python `mujoco` package on the Menagerie G1 from the
stored root pose (body 0) and joint positions.
"""
import sys

import mujoco
import numpy as np

data = np.load(sys.argv[1])
expected = {
    "fps": (np.int64, (1,)),
    "joint_pos": (np.float32, (None, 29)),
    "joint_vel": (np.float32, (None, 29)),
    "body_pos_w": (np.float32, (None, 30, 3)),
    "body_quat_w": (np.float32, (None, 30, 4)),
    "body_lin_vel_w": (np.float32, (None, 30, 3)),
    "body_ang_vel_w": (np.float32, (None, 30, 3)),
}
frames = data["joint_pos"].shape[0]
for key, (dtype, shape) in expected.items():
    array = data[key]
    assert array.dtype == dtype, f"{key}: dtype {array.dtype}, expected {dtype}"
    want = tuple(frames if d is None else d for d in shape)
    assert array.shape == want, f"{key}: shape {array.shape}, expected {want}"
assert int(data["fps"][0]) == 50, data["fps"]

model = mujoco.MjModel.from_xml_path(sys.argv[2])
names = [model.body(b).name for b in range(1, model.nbody)]
assert list(data["body_names"]) == names, "body order differs from MuJoCo's"
joint_names = [model.joint(j).name for j in range(1, model.njnt)]
assert list(data["joint_names"]) == joint_names, "joint order differs from MuJoCo's"

mj = mujoco.MjData(model)
worst = 0.0
for t in range(frames):
    mj.qpos[:3] = data["body_pos_w"][t, 0]
    mj.qpos[3:7] = data["body_quat_w"][t, 0]
    mj.qpos[7:] = data["joint_pos"][t]
    mujoco.mj_kinematics(model, mj)
    worst = max(worst, float(np.abs(mj.xpos[1:] - data["body_pos_w"][t]).max()))
    q = data["body_quat_w"][t]
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6), "quaternions are not unit"
print(f"ok {worst!r}")
