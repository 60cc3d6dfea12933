"""Where the iac_interfaces message definitions are, and a rosbags typestore built from them (no rclpy).

Used by the recorder, the monolithic bag writer and the bag analysis, so all three serialize and decode with
the same definitions: the installed share directory (ament index, else the interpreter's prefix) first, the
repository's source tree last.
"""
import os
import sys
from pathlib import Path

_SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / 'iac_interfaces' / 'msg'


def interface_msg_dirs():
    """Existing directories holding iac_interfaces' .msg files, most preferred first."""
    cands = []
    try:
        from ament_index_python.packages import get_package_share_directory
        cands.append(Path(get_package_share_directory('iac_interfaces')) / 'msg')
    except Exception:  # noqa: BLE001 -- not installed through ament (or no ament_index): try the prefixes
        pass
    for prefix in (sys.prefix, os.environ.get('VIRTUAL_ENV')):
        if prefix:
            cands.append(Path(prefix) / 'share' / 'iac_interfaces' / 'msg')
    cands.append(_SOURCE_MSG_DIR)
    out = []
    for c in cands:
        if c.is_dir() and any(c.glob('*.msg')) and c not in out:
            out.append(c)
    return out


def interface_msg_dir():
    """The preferred directory of iac_interfaces' .msg files; FileNotFoundError if there is none."""
    dirs = interface_msg_dirs()
    if not dirs:
        raise FileNotFoundError('iac_interfaces .msg files not found (run make setup)')
    return dirs[0]


def make_typestore(msg_dir=None):
    """A ROS 2 Jazzy rosbags typestore with every iac_interfaces message registered from its .msg text."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(Path(msg_dir or interface_msg_dir()).glob('*.msg')):
        types.update(get_types_from_msg(f.read_text(), f'iac_interfaces/msg/{f.stem}'))
    ts.register(types)
    return ts


def typestore_from_bag(bag_path):
    """A rosbags typestore built only from the message definitions stored in the bag (no ROS, no
    iac_interfaces needed): ``ts.deserialize_cdr(raw, connection.msgtype)`` decodes every message."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.EMPTY)
    types = {}
    with Reader(bag_path) as reader:
        for c in reader.connections:
            if c.msgdef.data:
                types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
    ts.register(types)
    return ts
