"""Errors raised by the TAC core: each names the thing at fault and the reason."""


class TacError(Exception):
    """Base class of every error the core raises on bad input."""


class ConfigError(TacError):
    """A config file, key or value is invalid (names the file and the key)."""


class ArtifactError(TacError):
    """A dataset or model artifact is missing, corrupt or does not match the case."""


class SimulationError(TacError):
    """A simulation failed to initialise, solve or converge (names the case, OC and fault)."""
