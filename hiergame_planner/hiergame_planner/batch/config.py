"""Parameters of the batch path (the ``batch`` section of the configuration)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class BatchConfig:
    """How a study is cut into tasks and how its progress is shown (issue 12).

    chunk_steps: planning steps per task.  A task also builds (without solving) the step
        before its first, for the BR-prev baseline, so a chunk costs up to ``1/chunk_steps``
        extra building (none when its process has just built that step, as the previous task
        of its share, ``executors.run_processes``); 20 steps (20 s of data at the 1 s planning
        period) keep that at 5 % while a 600 s recording still gives 30 tasks to spread over
        workers.  Outputs do not depend on it.
    progress_interval_s: s between two plain progress lines on stderr when it is not a
        terminal (a terminal gets a bar redrawn at every finished task).
    """

    chunk_steps: int = 20
    progress_interval_s: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.chunk_steps, bool) or int(self.chunk_steps) != self.chunk_steps \
                or self.chunk_steps < 1:
            raise ValueError(f"batch.chunk_steps must be an integer >= 1, got "
                             f"{self.chunk_steps!r}")
        if self.progress_interval_s < 0:
            raise ValueError(f"batch.progress_interval_s must be >= 0, got "
                             f"{self.progress_interval_s!r}")
