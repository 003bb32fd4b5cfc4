"""A small client of Foxglove's WebSocket protocol (the `websockets` package): connect to a
live view, list the advertised channels, subscribe to the robot states and the scene, and
decode what arrives (JSON; protobuf with the schema the server advertised). Prints one JSON
object.

usage: foxglove_client.py URL STATES TIMEOUT_S
"""

import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


def protobuf_class(channel):
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def connect(url, deadline):
    while True:
        try:
            return await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)


async def main(url, wanted, timeout):
    deadline = time.monotonic() + timeout
    found = {"subprotocol": None, "server": None, "channels": {}, "states": [], "scenes": []}
    socket = await connect(url, deadline)
    found["subprotocol"] = socket.subprotocol
    channels = {}
    subscribed = {}
    async with socket:
        while time.monotonic() < deadline:
            if len(found["states"]) >= wanted and found["scenes"]:
                break
            try:
                frame = await asyncio.wait_for(socket.recv(), deadline - time.monotonic())
            except (asyncio.TimeoutError, websockets.ConnectionClosed):
                # The time is up, or the run ended and the server closed the connection.
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "serverInfo":
                    found["server"] = message["name"]
                elif message["op"] == "advertise":
                    for channel in message["channels"]:
                        channels[channel["id"]] = channel
                        found["channels"][channel["topic"]] = {
                            "schema": channel["schemaName"],
                            "encoding": channel["encoding"],
                        }
                    wanted_topics = ("/pushstack/robot_state", "/pushstack/scene")
                    subscriptions = []
                    for channel in message["channels"]:
                        if channel["topic"] in wanted_topics:
                            sub = len(subscribed) + 1
                            subscribed[sub] = channel
                            subscriptions.append({"id": sub, "channelId": channel["id"]})
                    if subscriptions:
                        await socket.send(
                            json.dumps({"op": "subscribe", "subscriptions": subscriptions})
                        )
                continue
            if frame[0] != 1:  # message data
                continue
            sub, log_time = struct.unpack_from("<IQ", frame, 1)
            payload = frame[13:]
            channel = subscribed[sub]
            if channel["encoding"] == "json":
                if len(found["states"]) < wanted:
                    state = json.loads(payload)
                    found["states"].append({"log_time": log_time, "state": state})
            elif channel["encoding"] == "protobuf":
                scene = protobuf_class(channel).FromString(payload)
                found["scenes"].append(
                    {"log_time": log_time, "ids": [e.id for e in scene.entities]}
                )
    print(json.dumps(found))


if __name__ == "__main__":
    asyncio.run(main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
