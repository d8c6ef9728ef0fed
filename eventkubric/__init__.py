"""EventKubric: synthetic event-camera datasets with ground-truth point tracks."""

__version__ = "0.1.0"
