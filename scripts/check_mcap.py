"""Read an slrkpm MCAP recording with the PyPI `mcap` reader (and the `mcap-ros2-support`
decoder for the full-precision channel) and check it without slrkpm's help: every channel has
one message per recorded step, the point cloud and the full-precision state of each frame agree,
and the JSON messages carry the fields their JSON schemas declare.

Usage: python check_mcap.py FILE.mcap [STATUS]

STATUS is the run's status the summary in the file must record (default: completed).
"""

import base64
import json
import sys
from collections import Counter

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path, status="completed"):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic: (summary.schemas[c.schema_id].name, c.message_encoding)
                  for c in summary.channels.values()}
        clouds, states, counts = {}, {}, Counter()
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            if schema.encoding == "jsonschema":
                body = json.loads(message.data)
                declared = set(json.loads(schema.data)["required"])
                missing = declared - set(body)
                assert not missing, f"{channel.topic}: {missing} missing"
                if schema.name == "foxglove.PointCloud":
                    clouds[(channel.topic.rsplit("/", 1)[0], message.log_time)] = body
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(
                topics=[t for t, (s, _) in topics.items() if s == "slrkpm/msg/ParticleFrame"]):
            states[(channel.topic.rsplit("/", 1)[0], message.log_time)] = msg
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert len(set(counts.values())) == 1, f"message counts differ per topic: {counts}"
    assert clouds and clouds.keys() == states.keys(), "one point cloud per state frame"
    for key, cloud in clouds.items():
        dtype = np.dtype({"names": [f["name"] for f in cloud["fields"]],
                          "formats": ["<f4" if f["type"] == 7 else "<u4" for f in cloud["fields"]],
                          "offsets": [f["offset"] for f in cloud["fields"]],
                          "itemsize": cloud["point_stride"]})
        points = np.frombuffer(base64.b64decode(cloud["data"]), dtype=dtype)
        state = states[key]
        x = np.asarray(state.position).reshape(-1, 3)
        assert len(points) == len(x), key
        for i, axis in enumerate("xyz"):
            assert np.array_equal(points[axis], x[:, i].astype(np.float32)), (key, axis)
        for field in ("eps_p", "temperature", "plastic_strain_rate", "damage"):
            assert np.array_equal(points[field],
                                  np.asarray(getattr(state, field), dtype=np.float32)), (key, field)
        v = np.asarray(state.velocity).reshape(-1, 3)
        assert np.array_equal(points["speed"], np.linalg.norm(v, axis=1).astype(np.float32)), key
        assert round(state.time * 1e9) == key[1], key
    run = json.loads(metadata["summary"]["summary.json"])
    assert run["status"] == status, (run["status"], status)
    assert run["scenario"] == metadata["slrkpm"]["scenario"]
    frames = next(iter(counts.values()))
    print(f"{path}: {len(topics)} channels, {frames} messages each, "
          f"{len(clouds)} point clouds equal to their full-precision frames, run {status}: ok")


if __name__ == "__main__":
    main(*sys.argv[1:3])
