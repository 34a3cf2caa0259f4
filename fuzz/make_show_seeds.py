#!/usr/bin/env python3
"""Writes the seed corpora of the e131, artnet and osc targets (fuzz/README.md, "Seeds"): well-formed
packets laid out as ANSI E1.31-2018 tables 4-1 to 4-3 and Art-Net 4's ArtDmx, ArtSync and ArtPoll
(the layouts of tests/support/show_packets.hpp), each with the control personality's slots,
and OSC 1.0 messages of the address map (docs/show-control.md).
    fuzz/make_show_seeds.py fuzz/corpus
"""
import struct
import sys
from pathlib import Path


def e131_root(body_after_cid: bytes, vector: int, cid: bytes) -> bytes:
    tail = struct.pack(">I", vector) + cid + body_after_cid
    return struct.pack(">HH", 0x0010, 0) + b"ASC-E1.17\0\0\0" + struct.pack(">H", 0x7000 | (len(tail) + 2)) + tail


def e131_data(universe=1, slots=b"\0" * 512, priority=100, sequence=0, options=0, start_code=0, sync_address=0):
    dmp_tail = bytes([0x02, 0xA1]) + struct.pack(">HHH", 0, 1, len(slots) + 1) + bytes([start_code]) + slots
    dmp = struct.pack(">H", 0x7000 | (len(dmp_tail) + 2)) + dmp_tail
    name = b"papilio seed".ljust(64, b"\0")
    framing_tail = struct.pack(">I", 2) + name + struct.pack(">BHBBH", priority, sync_address, sequence, options, universe) + dmp
    framing = struct.pack(">H", 0x7000 | (len(framing_tail) + 2)) + framing_tail
    return e131_root(framing, 4, bytes([0xC1] * 16))


def e131_sync(sync_address=7962, sequence=3):
    tail = struct.pack(">IBHH", 1, sequence, sync_address, 0)
    return e131_root(struct.pack(">H", 0x7000 | (len(tail) + 2)) + tail, 8, bytes([0xC1] * 16))


def e131_discovery(universes=(1, 2)):
    disc_tail = struct.pack(">IBB", 1, 0, 0) + b"".join(struct.pack(">H", u) for u in universes)
    disc = struct.pack(">H", 0x7000 | (len(disc_tail) + 2)) + disc_tail
    tail = struct.pack(">I", 2) + b"papilio seed".ljust(64, b"\0") + b"\0" * 4 + disc
    return e131_root(struct.pack(">H", 0x7000 | (len(tail) + 2)) + tail, 8, bytes([0xC1] * 16))


def control(cue=0, speed=0, tempo=0, intensity=0, estop=0, size=512):
    s = bytearray(size)
    s[0:5] = bytes([cue, speed, tempo, intensity, estop])
    return bytes(s)


def artnet(opcode: int, rest: bytes) -> bytes:
    return b"Art-Net\0" + struct.pack("<H", opcode) + struct.pack(">H", 14) + rest


def artnet_dmx(port_address=0, slots=b"\0" * 512, sequence=0):
    return artnet(0x5000, struct.pack("<BBH", sequence, 0, port_address) + struct.pack(">H", len(slots)) + slots)


def osc_string(text: bytes) -> bytes:
    """OSC 1.0: NUL-terminated, padded with NULs to a multiple of 4 bytes."""
    return text + b"\0" * (4 - len(text) % 4)


def osc(path: bytes, *args) -> bytes:
    tags, data = b",", b""
    for kind, value in args:
        tags += kind
        if kind == b"i":
            data += struct.pack(">i", value)
        elif kind == b"f":
            data += struct.pack(">f", value)
        elif kind == b"d":
            data += struct.pack(">d", value)
        elif kind == b"h":
            data += struct.pack(">q", value)
        elif kind == b"s":
            data += osc_string(value)
    return osc_string(path) + osc_string(tags) + data


def main(out: Path):
    e = out / "e131"
    a = out / "artnet"
    o = out / "osc"
    for d in (e, a, o):
        d.mkdir(parents=True, exist_ok=True)
    seeds = {
        e / "data-full-universe.bin": e131_data(),
        e / "data-wake-speed-tempo.bin": e131_data(slots=control(15, 128, 128, 255)),
        e / "data-estop.bin": e131_data(slots=control(estop=255), sequence=9),
        e / "data-path-7-short.bin": e131_data(slots=control(107, size=6)),
        e / "data-preview.bin": e131_data(slots=control(15), options=0x80),
        e / "data-terminated.bin": e131_data(options=0x40),
        e / "data-start-code-dd.bin": e131_data(start_code=0xDD),
        e / "data-universe-63999.bin": e131_data(universe=63999, priority=200),
        e / "sync.bin": e131_sync(),
        # The direct personality's joints (two slots each, coarse then fine), synchronised on
        # universe 1 (section 6.2.4), and forcing it (options bit 5).
        e / "data-direct-synced.bin": e131_data(slots=bytes([0x80, 0x00, 0x70, 0x10] * 5), sync_address=1),
        e / "data-direct-force-sync.bin": e131_data(slots=bytes([0xFF, 0xFF, 0x00, 0x01] * 5), sync_address=1,
                                                   options=0x20, sequence=4),
        e / "discovery.bin": e131_discovery(),
        a / "dmx-full-universe.bin": artnet_dmx(),
        a / "dmx-flee-sequenced.bin": artnet_dmx(slots=control(35, 200), sequence=1),
        a / "dmx-two-slots.bin": artnet_dmx(slots=bytes([20, 0])),
        a / "dmx-port-address-7fff.bin": artnet_dmx(port_address=0x7FFF, slots=control(estop=255)),
        a / "sync.bin": artnet(0x5200, b"\0\0"),
        # Aux1 and Aux2 are "transmitted as zero"; a receiver takes an ArtSync whatever they hold.
        a / "sync-aux-set.bin": artnet(0x5200, b"\x01\xff"),
        # The direct personality's joints, sequenced, which the target buffers for its ArtSync.
        a / "dmx-direct-sequenced.bin": artnet_dmx(slots=bytes([0x80, 0x00, 0x70, 0x10] * 5), sequence=7),
        a / "poll.bin": artnet(0x2000, b"\x02\x00"),
        a / "poll-reply-opcode.bin": artnet(0x2100, b"\0" * 20),
        o / "wake.bin": osc(b"/papilio/wake"),
        o / "rest.bin": osc(b"/papilio/rest"),
        o / "stop.bin": osc(b"/papilio/stop"),
        o / "estop.bin": osc(b"/papilio/estop"),
        o / "reset.bin": osc(b"/papilio/reset"),
        o / "speed-float.bin": osc(b"/papilio/speed", (b"f", 0.5)),
        o / "speed-string.bin": osc(b"/papilio/speed", (b"s", b"fast")),
        o / "tempo-double.bin": osc(b"/papilio/tempo", (b"d", 1.25)),
        o / "tempo-auto.bin": osc(b"/papilio/tempo/auto"),
        o / "intensity-int64.bin": osc(b"/papilio/intensity", (b"h", 1)),
        o / "keypoint-int.bin": osc(b"/papilio/keypoint", (b"i", 4)),
        o / "bundle.bin": b"#bundle\0" + struct.pack(">Q", 1) + struct.pack(">i", 20) + osc(b"/papilio/wake"),
        # A bundle of two messages and a nested bundle (OSC 1.0: each element a sized message or bundle).
        o / "bundle-nested.bin": (lambda inner: b"#bundle\0" + struct.pack(">Q", 1)
                                  + struct.pack(">i", len(osc(b"/papilio/speed", (b"f", 0.5))))
                                  + osc(b"/papilio/speed", (b"f", 0.5))
                                  + struct.pack(">i", len(inner)) + inner)(
            b"#bundle\0" + struct.pack(">Q", 1) + struct.pack(">i", len(osc(b"/papilio/rest"))) + osc(b"/papilio/rest")),
    }
    for path, data in seeds.items():
        path.write_bytes(data)


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "fuzz/corpus"))
