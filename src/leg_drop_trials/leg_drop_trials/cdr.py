"""Read the few fields the recorder needs straight from CDR bytes: ``leg_common.cdr_view``."""
from __future__ import annotations

from leg_common.cdr_view import stamp_ns

__all__ = ['stamp_ns']
