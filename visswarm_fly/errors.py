"""The one error type for bad user input (a bad file, field or argument).

The command line turns it into one line on stderr and exit status 2; everything else
that goes wrong is a bug or a runtime failure and keeps its traceback.
"""


class InputError(ValueError):
    """Bad input from a user: the message names the file, the field and the problem."""
