"""Rewrites an mjlab npz with its bodies in breadth-first order and no names, like files from
Isaac Lab: the case understudy must refuse."""
import sys

import numpy as np

data = dict(np.load(sys.argv[1]))
order = np.argsort([n.count("_") for n in data["body_names"]], kind="stable")
for key in ("body_pos_w", "body_quat_w", "body_lin_vel_w", "body_ang_vel_w"):
    data[key] = data[key][:, order]
del data["body_names"], data["joint_names"]
np.savez(sys.argv[2], **data)
