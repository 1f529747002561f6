"""Ground-truth flight log as MCAP with JSON channels (readable by `mcap` tools and Foxglove)."""

from __future__ import annotations

import json

from mcap.writer import Writer

TOPICS = {
    "/truth/uav": "True vehicle state, scene frame (ENU)",
    "/truth/target": "Ground-truth target, scene frame (ENU)",
    "/setpoint": "Position setpoints the autopilot received, scene frame (ENU)",
    "/events": "Harness events (phases, failures)",
}


class McapLog:
    def __init__(self, path: str):
        self._f = open(path, "wb")
        self._w = Writer(self._f)
        self._w.start(profile="", library="fafp-sitl-harness")
        self._ch = {}
        for topic, title in TOPICS.items():
            schema = self._w.register_schema(name=topic.strip("/").replace("/", "."), encoding="jsonschema",
                                             data=json.dumps({"type": "object", "title": title}).encode())
            self._ch[topic] = self._w.register_channel(topic=topic, message_encoding="json", schema_id=schema)

    def write(self, topic: str, stamp: float, doc: dict) -> None:
        ns = int(stamp * 1e9)
        self._w.add_message(channel_id=self._ch[topic], log_time=ns, publish_time=ns,
                            data=json.dumps(doc).encode())

    def close(self) -> None:
        if self._f.closed:
            return
        self._w.finish()
        self._f.close()
