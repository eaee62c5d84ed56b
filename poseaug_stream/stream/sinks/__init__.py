"""Where poses go: programs (callback, queue), files (recorder, BVH), VMC, LSL, rerun, the terminal.

Optional dependencies load when a sink opens: python-osc (``vmc``), pylsl (``lsl``), rerun-sdk
(``viz``); a missing one raises :class:`~poseaug_stream.errors.MissingExtraError`.
"""

from poseaug_stream.stream.sinks.base import Sink
from poseaug_stream.stream.sinks.callback import CallbackSink, QueueSink
from poseaug_stream.stream.sinks.description import StreamDescription
from poseaug_stream.stream.sinks.lsl import LslSink
from poseaug_stream.stream.sinks.recorder import Recorder, StreamRecording, export_bvh, load_stream_recording
from poseaug_stream.stream.sinks.rerun_view import RerunSink
from poseaug_stream.stream.sinks.status import StatusLine, format_status
from poseaug_stream.stream.sinks.vmc import VmcSink

__all__ = ["CallbackSink", "LslSink", "QueueSink", "Recorder", "RerunSink", "Sink", "StatusLine", "StreamDescription",
           "StreamRecording", "VmcSink", "export_bvh", "format_status", "load_stream_recording"]
