"""Errors that point at the input that caused them.

Every problem with user input (a scene file, a mesh, a command-line value) is raised
as a :class:`JaxrtInputError`, which carries the file, the key path inside it and what
was expected.  The CLI prints ``str(error)`` on one line and exits non-zero without a
traceback; the Python API lets it propagate so callers can catch it.
"""

from __future__ import annotations


# What str.splitlines breaks at, shown escaped as repr does: a key or value from the
# user ("a\nb" is a valid YAML key) must not break the one-line message.
_LINE_BREAKS = {c: repr(chr(c))[1:-1] for c in (0x0A, 0x0B, 0x0C, 0x0D, 0x1C, 0x1D, 0x1E, 0x85, 0x2028, 0x2029)}


class JaxrtInputError(ValueError):
    """Bad user input, located precisely.

    **Arguments:**

    - `message`: what is wrong and what was expected.
    - `file`: the file the problem is in (scene file, mesh file, config), if any.
    - `key`: the key path inside that file, dotted with list indices, e.g.
      ``shapes[2].transform[0].rotate``; or a line reference such as ``line 12``.
    """

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.key = key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(self.file)
        if self.key:
            where.append(self.key)
        prefix = ": ".join(where)
        text = f"{prefix}: {self.message}" if prefix else self.message
        return text.translate(_LINE_BREAKS)


class SceneError(JaxrtInputError):
    """A scene file (or a file it references) is malformed."""
