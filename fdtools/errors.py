"""Error and warning types of fdtools.

Every error derives from :class:`FdtoolsError`, and each also mixes in the builtin a caller would
naturally catch (``ValueError``, ``FileNotFoundError``), so ``except ValueError`` keeps working.
The CLI turns any ``FdtoolsError`` into a one-line message and a non-zero exit code.
"""

from __future__ import annotations


class FdtoolsError(Exception):
    """Base class of every error fdtools raises on purpose."""


class FormatError(FdtoolsError, ValueError):
    """A source file is malformed; the message names the file and the problem."""

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):  # survive pickling back from an ingest worker process
        return (type(self), (self.path, self.problem))


class AudioDecodeError(FormatError):
    """libsndfile cannot decode an audio file (another decoder may); never raised for a damaged file."""


class NonFiniteError(FdtoolsError, ValueError):
    """Values about to be written, scored or used hold NaN or Inf; the message names what and where."""


class SourceNotFoundError(FdtoolsError, FileNotFoundError):
    """A source tree, file or store does not exist or has none of the expected content."""


class UnsafePickleError(FormatError):
    """A pickle asked to import or call something outside the allowed numpy/builtin set."""


class StoreError(FdtoolsError, ValueError):
    """A store is missing, incomplete, of another format version, or used the wrong way."""


class StaleStoreError(StoreError):
    """A store handle refers to a dataset that was replaced or removed after it was opened."""


class StoreVersionError(StoreError):
    """The store was written by an incompatible format version."""


class ValidationError(StoreError):
    """``validate`` found problems; ``problems`` lists every one of them."""

    def __init__(self, path: object, problems: list[str]) -> None:
        self.path = str(path)
        self.problems = list(problems)
        super().__init__(f"{self.path}: {len(self.problems)} problem(s): " + "; ".join(self.problems[:5]))

    def __reduce__(self):
        return (type(self), (self.path, self.problems))


class SplitError(FdtoolsError, ValueError):
    """A split scheme cannot be applied (missing members, empty split, bad split file)."""


class ConfigError(FdtoolsError, ValueError):
    """A pipeline file or command-line override is invalid."""


class TrainingError(FdtoolsError, RuntimeError):
    """Training cannot go on meaningfully: non-finite data or loss, a checkpoint that does not fit."""


class MissingDependencyError(FdtoolsError, ImportError):
    """An optional dependency is needed for this feature."""


class FdtoolsDataWarning(UserWarning):
    """Recoverable oddities in the data (length mismatch trimmed, gaps, missing members)."""
