"""Error text that keeps what a library wrapped."""
from __future__ import annotations


def with_cause(error: BaseException) -> str:
    """``error``'s text and that of the exception it was raised from, if it adds anything.

    python-can's ``CanInitializationError('could not create or configure socket')`` hides the OS error
    underneath (``[Errno 98] Address already in use``: another socket holds the udp_multicast port)."""
    text = str(error) or type(error).__name__
    cause = error.__cause__
    if cause is None or str(cause) in text:
        return text
    return f'{text} ({cause or type(cause).__name__})'
