"""The feet, contact forces and leg gap of the traced sideways fall (docs/results.md, "The crossing
step on tuned_range_up"): python docs/results/session27_20261224/side_r104_feet.py DIR, where DIR is
the run the section names (its trajectory.npz). Bodies 7 and 10 are the left and right feet."""
import sys

import numpy as np

z = np.load(f"{sys.argv[1]}/trajectory.npz")
t, xp = z["t"][:, 0], z["xpos"][:, 0]
for tt in np.arange(10.3, 11.26, 0.02):
    i = np.searchsorted(t, tt)
    print(f"{t[i]:.3f} stance {z['stance'][i, 0]} phase {z['phase'][i, 0]} com_x {z['torso_com'][i, 0, 0]:+.3f} "
          f"vx {z['qvel'][i, 0, 0]:+.2f} com_z {z['torso_com'][i, 0, 2]:.3f} "
          f"footL ({xp[i, 7, 0]:+.3f},{xp[i, 7, 1]:.2f},{xp[i, 7, 2]:.3f}) footR ({xp[i, 10, 0]:+.3f},{xp[i, 10, 1]:.2f},{xp[i, 10, 2]:.3f}) "
          f"Fz {np.round(z['foot_force'][i, 0, :, 2]).tolist()} gap {z['leg_gap'][i, 0]:+.3f}")
