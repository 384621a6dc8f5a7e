"""Error types of the design layer.

Thin subclasses of built-ins, in the style of python-control: a bad spec is a
``ValueError``, a numerical procedure that did not converge is a
``RuntimeError``.  The command line maps :class:`SpecError` to exit status 2 and
prints its one-line message, :class:`NoDesignError` (a well-posed problem without a
solution) to exit status 3.
"""

__all__ = ["SpecError", "NumericalError", "NoDesignError"]


class SpecError(ValueError):
    """Bad user input: the message is one line and names the field or file."""


class NumericalError(RuntimeError):
    """A numerical procedure failed; the message says what failed and what to try."""


class NoDesignError(RuntimeError):
    """No choice of the values a spec leaves to the toolkit meets a condition: the message names it (exit 3)."""
