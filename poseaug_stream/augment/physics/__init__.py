"""PoseAugment stage 2: physical optimisation of kinematic motion (Pinocchio + a dense QP solver).

Modules: ``config`` (all gains and weights), ``model`` (the SMPL body as a Pinocchio model,
per-frame dynamics terms), ``qp`` (the per-frame QP, reduced to the reaction forces),
``qp_solvers`` (DAQP, ProxQP, quadprog, PIQP behind one interface), ``optimize`` (one
sequence: tracking, integration, fallback), ``executors`` (many sequences: worker processes or
Ray), ``reference`` (the straightforward three-block formulation, for tests
and the benchmark), ``bench``, ``plot`` and ``blas``.

Entry points::

    from poseaug_stream.augment.physics import PhysicsConfig, optimize_motion, optimize_sequences
    result = optimize_motion(motion)                   # PhysicsResult: .motion, .fallback_frames
    motions = optimize_sequences(motions, PhysicsConfig(), executor="process")   # or "ray"
"""

from __future__ import annotations

from typing import Any

from poseaug_stream.augment.physics.config import PhysicsConfig

_LAZY = {
    "optimize_motion": "poseaug_stream.augment.physics.optimize",
    "PhysicsResult": "poseaug_stream.augment.physics.optimize",
    "optimize_sequences": "poseaug_stream.augment.physics.executors",
    "optimize_files": "poseaug_stream.augment.physics.executors",
    "build_body_model": "poseaug_stream.augment.physics.model",
    "BodyModel": "poseaug_stream.augment.physics.model",
}

__all__ = ["PhysicsConfig", *_LAZY]


def __getattr__(name: str) -> Any:
    # Pinocchio and ProxQP load on first use, not when the package is imported.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
