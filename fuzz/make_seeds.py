#!/usr/bin/env python3
"""Seed corpora for the fuzz targets, from the project's own files:

- gltf_loader: each scene in scenes/ as one GLB file (its JSON and its
  buffer in one), and as glTF text with the buffer in a data: URI;
- scene_bundle: each scene's glTF text naming `buffer.bin` (which the
  target writes beside it), and the hostile URIs of tests/hostile_scenes.rs;
- checkpoint: tests/data/cornell-16x16-it2.ckpt without its checksum;
- worker_requests, coordinator_replies: nothing (the fuzzer starts from
  the empty input; the messages are small);
- every target: the inputs it found failing once, in tests/data/fuzz/
  (named TARGET-what.ext), replayed first.

Usage: python3 fuzz/make_seeds.py (from anywhere); writes fuzz/corpus/.
"""
import base64
import json
import pathlib
import struct

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"


def glb(doc, binary):
    """A GLB container of `doc` (a dict) and `binary` (its buffer 0)."""
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text
    chunks += struct.pack("<I4s", len(binary), b"BIN\0") + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def write(target, name, data):
    folder = CORPUS / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


for scene in sorted((ROOT / "scenes").glob("*/scene.gltf")):
    name = scene.parent.name
    doc = json.loads(scene.read_text())
    binary = (scene.parent / doc["buffers"][0]["uri"]).read_bytes()
    packed = json.loads(json.dumps(doc))
    del packed["buffers"][0]["uri"]
    write("gltf_loader", f"{name}.glb", glb(packed, binary))
    embedded = json.loads(json.dumps(doc))
    embedded["buffers"][0]["uri"] = (
        "data:application/octet-stream;base64," + base64.b64encode(binary).decode()
    )
    write("gltf_loader", f"{name}-embedded.gltf", json.dumps(embedded).encode())
    beside = json.loads(json.dumps(doc))
    # The target's buffer.bin holds 4,096 bytes: a scene's own is larger,
    # so the views past it are refused, the others reached.
    beside["buffers"][0]["uri"] = "buffer.bin"
    write("scene_bundle", f"{name}.gltf", json.dumps(beside).encode())
    for i, uri in enumerate(
        ["../secret.bin", "%2e%2e/secret.bin", "/etc/hostname", "file:///etc/hostname",
         "image.png", "./buffer.bin"]
    ):
        hostile = json.loads(json.dumps(beside))
        hostile["buffers"][0]["uri"] = uri
        write("scene_bundle", f"{name}-uri{i}.gltf", json.dumps(hostile).encode())

# Every input a target found failing, kept as a regression seed: each
# run replays it first (tests/data/fuzz/TARGET-what.ext).
for found in sorted((ROOT / "tests" / "data" / "fuzz").glob("*-*")):
    write(found.name.split("-")[0], found.name, found.read_bytes())

ckpt = (ROOT / "tests" / "data" / "cornell-16x16-it2.ckpt").read_bytes()
write("checkpoint", "cornell-16x16-it2.body", ckpt[:-32])
print(f"seeds written to {CORPUS}")
