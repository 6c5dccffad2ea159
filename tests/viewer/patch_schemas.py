#!/usr/bin/env python3
"""Copies an MCAP run log, replacing each `jsonschema` schema whose name has a vendored file in
foxglove/schemas/ (foxglove.SceneUpdate -> SceneUpdate.json, ...) with that file's content.
Messages, channels and times are kept. Used to check the viewer test passes once the log embeds
the official schemas.  Usage: patch_schemas.py IN.mcap OUT.mcap [SCHEMA_DIR]   (pip install mcap)"""
import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def main() -> None:
    src, dst = sys.argv[1], sys.argv[2]
    schema_dir = Path(sys.argv[3] if len(sys.argv) > 3 else Path(__file__).resolve().parents[2] / "foxglove/schemas")
    vendored = {}
    for f in schema_dir.glob("*.json"):
        vendored[json.loads(f.read_text())["title"]] = f.read_bytes()
    with open(src, "rb") as fin, open(dst, "wb") as fout:
        reader = make_reader(fin)
        header = reader.get_header()
        writer = Writer(fout, compression=CompressionType.NONE)
        writer.start(profile=header.profile, library=header.library)
        summary = reader.get_summary()
        if summary is None:
            sys.exit(f"{src}: no summary section")
        schema_ids, channel_ids, replaced = {}, {}, []
        for schema in summary.schemas.values():
            data = schema.data
            if schema.encoding == "jsonschema" and schema.name in vendored:
                data = vendored[schema.name]
                replaced.append(schema.name)
            schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, data)
        for channel in summary.channels.values():
            channel_ids[channel.id] = writer.register_channel(
                channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0), channel.metadata
            )
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(
                channel_ids[channel.id], message.log_time, message.data, message.publish_time, message.sequence
            )
        writer.finish()
    print(f"{dst}: replaced schemas {sorted(set(replaced))}")


if __name__ == "__main__":
    main()
