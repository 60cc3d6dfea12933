"""Reading one topic of a recorded bag with rosbags alone (the tests' truth for what was recorded)."""
from pathlib import Path

from rosbags.highlevel import AnyReader


def messages(bag, topic):
    """[(decoded message, raw CDR bytes)] of ``topic`` in the bag, in order; [] if the bag has no such topic
    (``AnyReader.messages(connections=[])`` would be every message)."""
    with AnyReader([Path(bag)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            return []
        return [(reader.deserialize(raw, c.msgtype), bytes(raw)) for c, _, raw in reader.messages(connections=conns)]
