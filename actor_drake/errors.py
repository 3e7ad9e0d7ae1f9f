"""Errors that users can cause. The CLI prints them as one line and exits non-zero."""


class ActorError(Exception):
    """Base class: a problem with the user's input or set-up, with a message naming it."""


class PointCloudError(ActorError, ValueError):
    """An empty, non-finite or too small point cloud."""


class MeshError(ActorError, ValueError):
    """An unreadable, empty or unusable mesh."""


class UnknownCategoryError(ActorError, KeyError):
    """A category or object name that the project does not know."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else "unknown category"


class WeightsError(ActorError, FileNotFoundError):
    """Missing or incompatible network weights."""


class ConfigError(ActorError, ValueError):
    """An invalid scenario or config value."""


class EstimationError(ActorError, ValueError):
    """Degenerate input to pose estimation (too few, collinear or flat points)."""


class PathError(ActorError, ValueError):
    """A path the user gave that cannot be read or written as asked: missing, a folder
    where a file is expected (or the reverse), not permitted, or not decodable."""


class CheckpointError(ActorError, ValueError):
    """A training checkpoint that cannot be read (truncated, garbage, another format)."""


class InputWarning(UserWarning):
    """A user input that was changed to be usable (e.g. a large cloud subsampled); the
    CLI prints it as one line on stderr."""


class EpisodeError(ActorError):
    """An explore episode that ran but did nothing (every proposed action rejected): no
    cloud, no reconstruction, no pose. The message says why the actions were rejected."""
