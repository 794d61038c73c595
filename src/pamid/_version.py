"""The package version (one place: the package metadata reads it, so does ``pamid --version``)."""

__version__ = "0.1.0"
