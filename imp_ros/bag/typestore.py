"""The rosbags typestore of this project: ROS 2 Jazzy types plus ``imp_msgs``.

The ``imp_msgs`` definitions are read from their ``.msg`` source files, so bags can be
written and read without the generated ``imp_msgs`` Python module. No rclpy import.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_typestore, get_types_from_msg
from rosbags.typesys.store import Typestore

PACKAGE = 'imp_msgs'
"""Name of the project's interface package."""


class MsgDefsNotFoundError(FileNotFoundError):
    """No folder with the ``imp_msgs`` ``.msg`` files was found."""


def msg_dir_candidates() -> list[Path]:
    """Folders that may hold ``imp_msgs/msg/*.msg``, in order of preference.

    Returns:
        The repository's ``msg_defs/msg``, then ``<prefix>/share/imp_msgs/msg`` for every
        prefix in ``AMENT_PREFIX_PATH`` and for the running interpreter's prefix.
    """
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return [
        Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg',
        *(Path(p) / 'share' / PACKAGE / 'msg' for p in prefixes),
    ]


def find_msg_dir() -> Path:
    """The first folder of :func:`msg_dir_candidates` that holds at least one ``.msg`` file.

    Raises:
        MsgDefsNotFoundError: None of the candidates holds a ``.msg`` file.
    """
    candidates = msg_dir_candidates()
    for folder in candidates:
        if folder.is_dir() and any(folder.glob('*.msg')):
            return folder
    msg = f'No {PACKAGE} .msg files found; looked in: {", ".join(map(str, candidates))}'
    raise MsgDefsNotFoundError(msg)


@lru_cache(maxsize=1)
def make_typestore() -> Typestore:
    """The ROS 2 Jazzy typestore with every ``imp_msgs`` message registered.

    Each ``<Name>.msg`` becomes ``imp_msgs/msg/<Name>``. The result is cached: every caller
    shares one typestore, do not register conflicting types on it.

    Raises:
        MsgDefsNotFoundError: The ``imp_msgs`` sources are not found.
    """
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(find_msg_dir().glob('*.msg')):
        types.update(get_types_from_msg(path.read_text('utf8'), f'{PACKAGE}/msg/{path.stem}'))
    store.register(types)
    return store
