"""The exceptions of relight. Each carries the one-line message the ``relight`` CLI prints
(without its ``relight:`` prefix); catch :class:`Error` for all of them."""


class Error(Exception):
    """Any error of relight."""


class NoFaceError(Error, LookupError):
    """No face was found in the photo, or the face asked for (``face=N``) is not there.
    (The CLI exits with code 3 for the first.)"""


class InputError(Error, ValueError):
    """A bad image (shape, dtype, size, a file that does not decode), landmark file or argument."""


class LightingError(InputError):
    """A lighting file, dict, HDR environment or coefficient array that cannot be read."""


class ModelError(Error, RuntimeError):
    """The face models or the person matte could not be loaded or run."""


class FileError(Error, OSError):
    """A file could not be read or written (the operating system's reason is in the message)."""


class OutputError(Error, FileExistsError):
    """An output would overwrite an existing file (pass ``force=True``) or an input (never
    allowed), or could not be encoded."""
