"""Motion data: the MotionSequence and ImuSequence records, their file formats, importers, resampling,
procedural motion (``procedural``: the built-in generator) and its datasets (``procedural_dataset``)."""

from poseaug_stream.data.motion import MotionSequence, load_motion, save_motion

__all__ = ["MotionSequence", "load_motion", "save_motion"]
