"""The one exception type for user mistakes.

Every wrong path, corrupt file or incompatible checkpoint raises :class:`InputError`
with a message that names the file and says what was expected. The command line
(``python -m agn_lite ...``) catches exactly this type, prints the message on one
line and exits with status 2, so students never see a traceback for their own typo.
It subclasses ``ValueError`` so ordinary ``except ValueError`` code keeps working.
"""


class InputError(ValueError):
    """A user-facing error: bad path, malformed file, incompatible checkpoint."""
