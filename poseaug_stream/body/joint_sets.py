"""The SMPL-24 joint sets of TransPose (Yi et al. 2021), as data.

Values as in TransPose's ``config.py`` (``joint_set``) and ``evaluate.py`` (the SIP mask): the
five leaf joints Pose-S1 locates, the 15 "reduced" joints whose rotations Pose-S3 predicts, the
joints the metrics ignore (set to identity in prediction and ground truth), and the four joints
of the SIP error (hips and shoulders). Indices are SMPL order
(:data:`poseaug_stream.body.skeleton.JOINT_NAMES`).
"""

from __future__ import annotations

LEAF_JOINTS: tuple[int, ...] = (7, 8, 12, 20, 21)  # ankles, neck, wrists
FULL_JOINTS: tuple[int, ...] = tuple(range(1, 24))  # every joint but the root
REDUCED_JOINTS: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19)
IGNORED_JOINTS: tuple[int, ...] = (0, 7, 8, 10, 11, 20, 21, 22, 23)
SIP_JOINTS: tuple[int, ...] = (1, 2, 16, 17)  # hips and shoulders
# Toe joints: the foot points whose motion drives Trans-B1 and whose speed labels contact.
FOOT_JOINTS: tuple[int, ...] = (10, 11)  # left, right

NUM_LEAF = len(LEAF_JOINTS)
NUM_FULL = len(FULL_JOINTS)
NUM_REDUCED = len(REDUCED_JOINTS)
