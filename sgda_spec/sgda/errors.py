"""The SGDA application's one error root.

``SgdaError`` is every error the application raises for input the user can fix: a configuration that
cannot run (``ConfigError``, and of it ``MergeError`` and ``ExecutorError``), an unknown plugin name
(``PluginError``), conditions outside their space (``InvalidConditions``), a job stopped by bad input
(``JobError``), a file that is no episode file (the simulator's ``EpisodeFileError``). It is a
``BadInput`` of the core, so ``sgda-spec`` exits 2 with its message, and a ``ValueError``, which is
what callers of the library caught before the family had a root. Anything else a command raises (a
plugin's own ``ValueError`` included) is a bug: exit 3 with its traceback. A damaged run directory is
an ``OSError`` (``store.DamagedFile``), which ``sgda-spec`` treats as bad input, as it does every file
it cannot read.
"""

from __future__ import annotations

from sgda_spec import BadInput

__all__ = ["SgdaError"]


class SgdaError(BadInput, ValueError):
    """Bad input to the SGDA application (see the module's text for the family)."""
