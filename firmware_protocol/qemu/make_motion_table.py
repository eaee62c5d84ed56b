"""Write the firmware's motion table (``motion_table.c``) at build time.

    python make_motion_table.py -o BUILD/motion_table.c [--seconds 4] [--rate 60]

Run by CMakeLists.txt with the Python that has poseaug_stream installed (POSEAUG_PYTHON).
The table comes from ``poseaug_stream.stream.mock.firmware_table`` (see there); the C file is
only written when its content changes, so a rebuild does not relink for nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # a checkout without pip install -e

from poseaug_stream.stream.mock.firmware_table import (TABLE_RATE_HZ, TABLE_SECONDS,  # noqa: E402
                                                       motion_table_c, motion_table_recording)
from poseaug_stream.utils.atomic import atomic_write_text  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    p.add_argument("-o", "--output", type=Path, required=True, help="motion_table.c to write")
    p.add_argument("--seconds", type=float, default=TABLE_SECONDS, help="table length in seconds")
    p.add_argument("--rate", type=int, default=TABLE_RATE_HZ, help="sample rate in Hz")
    args = p.parse_args()
    rec = motion_table_recording(args.seconds, args.rate)
    text = motion_table_c(rec, origin=f"generated walk, {args.seconds:g} s at {args.rate} Hz")
    if not args.output.exists() or args.output.read_text() != text:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.output, text)
    print(f"make_motion_table: {rec.num_samples} samples x {len(rec.site_ids)} sensors -> {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
