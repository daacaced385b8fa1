"""The package's exceptions: what a user did wrong, as opposed to a bug of the package.

The CLI turns :class:`ShrinkSamplerError` (and ``OSError`` on paths the user gave) into a
one-line message and exit status 2; anything else is a bug and is shown with its traceback.
Both user-facing types also derive from :class:`ValueError`, so code written against the
package's earlier promise ("bad input raises ValueError") keeps working.
"""

from __future__ import annotations

__all__ = ["ShrinkSamplerError", "ConfigurationError", "FileFormatError"]


class ShrinkSamplerError(Exception):
    """Base of every error the package raises on purpose."""


class ConfigurationError(ShrinkSamplerError, ValueError):
    """An option, argument, suite or run specification that cannot be used as given."""


class FileFormatError(ShrinkSamplerError, ValueError):
    """A file that is damaged, of another kind, or saved for something else."""
