"""PyBullet without its banners: the C library prints "pybullet build time: ..." (stderr) on import
and "argv[0]=" (stdout) on connect straight to the file descriptors, past Python's sys.stdout, into
every node's output (and a pipe's libc buffer, where it surfaces later). Both are silenced here,
nothing else: errors of either call are Python exceptions, printed after the descriptors are back."""
from __future__ import annotations

import contextlib
import ctypes
import os
import sys

_libc = ctypes.CDLL(None)


@contextlib.contextmanager
def c_output_silenced(descriptors=(1,)):
    """Point ``descriptors`` at /dev/null for the block; C output buffered inside goes with them."""
    sys.stdout.flush()
    sys.stderr.flush()
    _libc.fflush(None)
    saved = [os.dup(fd) for fd in descriptors]
    try:
        with open(os.devnull, 'wb') as null:
            for fd in descriptors:
                os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                _libc.fflush(None)
    finally:
        for fd, copy in zip(descriptors, saved):
            os.dup2(copy, fd)
            os.close(copy)


with c_output_silenced((1, 2)):
    import pybullet  # noqa: E402  (the import banner)
    from pybullet_utils.bullet_client import BulletClient  # noqa: E402


def connect(gui: bool = False) -> BulletClient:
    """A physics client, DIRECT unless ``gui``, without the "argv[0]=" line."""
    with c_output_silenced((1,)):
        return BulletClient(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)


__all__ = ['pybullet', 'BulletClient', 'connect', 'c_output_silenced']
