"""Crafted cameras for the geometry tests: level OpenCV poses and an exact pinhole projection."""

import numpy as np


def look_pose(centre, yaw_deg):
    """Camera-to-world [R | c] of a level OpenCV camera (y down) at ``centre``, yaw about -y."""
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return np.concatenate([R, np.asarray(centre, float)[:, None]], axis=1)


def project(pose, xyz, focal, size):
    """Pixels (N, 2) of points (N, 3) seen from ``pose``; principal point at the centre."""
    w, h = size
    cam = (xyz - pose[:, 3]) @ pose[:, :3]
    return np.stack([focal * cam[:, 0] / cam[:, 2] + (w - 1) / 2,
                     focal * cam[:, 1] / cam[:, 2] + (h - 1) / 2], axis=1)
