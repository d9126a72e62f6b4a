"""The base of every exception comanip raises on purpose (standard library only: the FMUs carry it).

``comanip.Error`` is this class (``comanip.orchestrator.errors`` re-exports it): the models' own
exceptions (``plant``, ``controller``), the wire protocols' (``hil_link``) and the orchestrator's all
derive from it, each also from the standard exception it always was (``ParameterError`` is still a
``ValueError``), so ``except comanip.Error`` catches every error comanip means, and code that caught the
standard kind keeps working.  It lives here, in the one sub-package every FMU and the orchestrator share,
so that an FMU needs nothing beyond ``plant`` and ``controller``.

Not an Error: ``Interrupted`` (Ctrl-C, SIGTERM) stays a ``KeyboardInterrupt``, so that an
``except Exception`` never swallows a stop.
"""

__all__ = ["Error"]


class Error(Exception):
    """Base of every exception comanip raises on purpose (``comanip.Error``)."""
