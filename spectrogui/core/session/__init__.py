"""The session store: one crash-safe SQLite file per recording session.

See :mod:`.store` for the file API and :mod:`.schema` for the layout.
"""

from spectrogui.core.session.errors import SessionError
from spectrogui.core.session.models import (
    Exclusion,
    LabelEvent,
    Note,
    RangeLabel,
    SpectraTable,
    TrialInfo,
)
from spectrogui.core.session.schema import SCHEMA_VERSION
from spectrogui.core.session.store import SESSION_SUFFIX, Session, default_author

__all__ = [
    "Session",
    "SessionError",
    "SCHEMA_VERSION",
    "SESSION_SUFFIX",
    "TrialInfo",
    "LabelEvent",
    "Exclusion",
    "Note",
    "RangeLabel",
    "SpectraTable",
    "default_author",
]

from spectrogui.core.session.recorder import Recorder  # noqa: E402 (the recorder builds on the store above)

__all__ += ["Recorder"]
