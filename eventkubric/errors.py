"""One exception family so the CLI can turn any expected failure into one line and exit status 2."""


class EventKubricError(Exception):
    """Base of every error a user can cause and fix (bad config, missing file, ...)."""

    exit_status = 2  # what the CLI returns for it: bad input


class NativeCrashError(EventKubricError):
    """A child process doing a command's work died by a signal (segfault, abort, OOM kill): not bad input."""

    exit_status = 1


class ConfigError(EventKubricError):
    """A configuration key is unknown, mistyped or holds an impossible value."""


class AssetError(EventKubricError):
    """An asset file is missing, unreadable or not a usable mesh/image."""


class UnusableMeshError(AssetError):
    """A mesh file reads but holds no solid to simulate: no triangles, non-finite or flat vertices."""


class WeightsError(EventKubricError):
    """Network weights are missing or do not match the expected checkpoint."""


class InputError(EventKubricError):
    """Arrays or files handed to a stage violate its documented contract."""


class SampleError(EventKubricError):
    """A sample file is missing, truncated or does not follow the data contract."""


class DatasetError(EventKubricError):
    """An output dataset folder cannot be used as asked (config mismatch, unwritable, ...)."""


class SimulationError(EventKubricError):
    """Physics failed for this seed (no overlap-free placement, explosion); the sample may be retried."""


class RenderError(EventKubricError):
    """Blender failed to render or wrote incomplete passes; the sample may be retried."""
