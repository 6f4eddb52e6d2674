"""Load and validate a core's configuration from params files, the same way its node does."""
from __future__ import annotations

import os
from typing import Iterable, Sequence

from .param_spec import ParameterSet, ParamSpec
from .params_file import config_path, node_parameters


def load_config(specs: ParameterSet | Iterable[ParamSpec], node_name: str, config_files: Sequence[str],
                override_files: Sequence[str | os.PathLike] = (), overrides: dict | None = None) -> dict:
    """Values for ``specs`` as node ``node_name`` would see them, every value and rule checked.

    ``config_files`` are names of installed config files (``leg.yaml``); ``override_files`` are a
    user's params files (``--params-file my_rig.yaml``), applied after them; ``overrides`` last (-p).
    """
    paths = [config_path(name) for name in config_files] + [os.fspath(p) for p in override_files]
    values = node_parameters(paths, node_name)
    values.update(overrides or {})
    return ParameterSet.of(specs).resolve(values)
