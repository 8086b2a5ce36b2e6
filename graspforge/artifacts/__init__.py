"""Artifact kinds: each module holds one kind's schemas / array layout and its typed reader."""

from graspforge.artifacts.base import ArtifactReader, SchemaVersionError

__all__ = ["ArtifactReader", "SchemaVersionError"]
