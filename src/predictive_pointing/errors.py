"""Domain errors: each subclasses the builtin a caller would expect to catch.

Messages are one line and name the file, field or key at fault and what was expected.
"""


class PointingError(Exception):
    """Base class of every error this package raises on purpose."""


class DataError(PointingError, ValueError):
    """Input data is malformed: bad file, column, values or sampling."""


class ConfigError(PointingError, ValueError):
    """A configuration key or value is missing or invalid."""


class FetchError(PointingError, OSError):
    """A remote download failed or delivered something other than the expected file."""


class ChecksumError(FetchError):
    """A downloaded file's checksum does not match the record's."""


class CheckpointError(PointingError, ValueError):
    """A model checkpoint is corrupted, foreign, or does not match its config."""


class TimingError(ConfigError):
    """A timing configuration would let a controller see the future."""
