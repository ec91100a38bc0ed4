"""Files that cncinterp writes and reads, one module per job:

- trajectory.py: the trajectory CSV writer (``TrajectoryWriter``) and its resolution;
- errors.py: the errors CSV writer of ``simulate`` (``ErrorsWriter``);
- reader.py: the trajectory CSV reader (``read_trajectory``), with the file's line on errors;
- atomic.py: output files that appear whole or not at all (``atomic_output``);
- rows.py: the compiled number formatting both writers use.

    from cncinterp.output import TrajectoryWriter, atomic_output
    with atomic_output("traj.csv") as f:
        writer = TrajectoryWriter(f, machine)
        writer.write(pos_mm, line)           # chunks of consecutive servo ticks
    summary = writer.summary()
"""

from .atomic import atomic_output
from .errors import CURRENT_DECIMALS, ERROR_COLUMNS, ERROR_MM_DECIMALS, ErrorsWriter
from .reader import (READ_BLOCK, TrajectoryFormatError, TrajectoryInfo, coarsest_resolution,
                     is_trajectory_header, parse_metadata, position_resolution, read_metadata,
                     read_rows, read_trajectory)
from .rows import DIGIT_PAIRS, format_rows, time_decimals, write_rows
from .trajectory import (ACC_DECIMALS, VEL_DECIMALS, TrajectoryWriter, metadata_line,
                         position_decimals)

__all__ = ["ACC_DECIMALS", "CURRENT_DECIMALS", "DIGIT_PAIRS", "ERROR_COLUMNS",
           "ERROR_MM_DECIMALS", "READ_BLOCK", "VEL_DECIMALS", "ErrorsWriter",
           "TrajectoryFormatError", "TrajectoryInfo", "TrajectoryWriter", "atomic_output",
           "coarsest_resolution", "format_rows", "is_trajectory_header", "metadata_line",
           "parse_metadata", "position_decimals", "position_resolution", "read_metadata",
           "read_rows", "read_trajectory", "time_decimals", "write_rows"]
