"""Errors of the analysis layer (reported by the CLI as one line, without a traceback)."""


class AnalysisError(ValueError):
    """Input files or options that cannot give the requested result; the message says why."""
