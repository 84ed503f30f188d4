"""The project's errors: every expected failure is a :class:`ShearcellError`, which the CLI
reports as one line naming the file, field or step, without a traceback."""


class ShearcellError(Exception):
    """Base of every expected failure (bad input, a refused run, an engine failure); the
    message says what was expected and where."""


class AnalysisError(ShearcellError, ValueError):
    """Input files or options that cannot give the requested result; the message says why."""
