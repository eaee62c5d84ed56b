"""Procedural SMPL-24 motion: the toolkit's built-in data, no dataset needed.

``generate_motion(kind, ...)`` designs feet (planted steps, swing arcs), pelvis, trunk, arms and
gaze for one of ``GENERATED_KINDS``, then solves the legs by analytic IK so planted feet do not
slip. Modules: ``curves`` (smooth profiles), ``style`` (the seeded performer), ``feet`` (foot
trajectories), ``pelvis`` and ``upper`` (body parts), ``gait`` (stepping), ``plan`` (the designed
motion), ``solve`` (plan -> joint rotations), kinds in ``locomotion``, ``stairs``, ``in_place``,
``sit`` and ``mixed``, and the entry point in ``generate``.
"""

from poseaug_stream.data.procedural.generate import GENERATED_KINDS, generate_motion, normalise_kind

__all__ = ["GENERATED_KINDS", "generate_motion", "normalise_kind"]
