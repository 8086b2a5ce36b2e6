"""Error types and the exit codes the CLI maps them to.

Every error a user can cause (bad input, a missing artifact) is a ``GraspforgeError``
subclass whose message is one line naming the file/object and the problem; the CLI prints
it without a traceback and exits with the class's ``exit_code`` (2 is left to typer/click: a bad
command line).
"""

from __future__ import annotations

EXIT_FAILURE = 1  # unexpected internal error (a bug): traceback with -v
EXIT_INVALID_INPUT = 3  # the inputs (manifest, mesh, pipeline file, config) are invalid
EXIT_STAGE_FAILED = 4  # a stage could not complete (a unit of work failed)
EXIT_INTEGRITY = 5  # an artifact failed its audit (hash, schema or lineage mismatch)
EXIT_NOT_FOUND = 6  # an artifact reference does not resolve
EXIT_REGRESSION = 7  # a gate failed: the evaluation regressed against its reference (published anyway)


class GraspforgeError(Exception):
    """Base class of errors reported to the user as one line."""

    exit_code: int = EXIT_FAILURE


class InvalidInputError(GraspforgeError):
    """An input file, parameter or object is invalid."""

    exit_code = EXIT_INVALID_INPUT


class StageFailedError(GraspforgeError):
    """A stage could not finish its work."""

    exit_code = EXIT_STAGE_FAILED


class IntegrityError(GraspforgeError):
    """An artifact's content does not match its manifest."""

    exit_code = EXIT_INTEGRITY


class ArtifactNotFoundError(GraspforgeError):
    """An artifact reference (id, prefix or STAGE:latest) does not resolve."""

    exit_code = EXIT_NOT_FOUND


class RegressionError(GraspforgeError):
    """A nightly gate failed: a metric regressed against the reference evaluation."""

    exit_code = EXIT_REGRESSION
