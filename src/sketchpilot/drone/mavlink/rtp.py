"""H.264 over RTP (RFC 3550, RFC 6184), as PX4's simulated cameras and QGroundControl
speak it on UDP 5600: packetizing for the emulator, depacketizing for the driver.

Pure: bytes in, bytes out. Payload type 96, 90 kHz timestamps, packetization-mode 1:
NAL units that fit go in one packet each (Single NAL Unit), larger ones are split into
FU-A fragments; the marker bit ends each picture. The depacketizer rebuilds Annex-B
access units (start codes before every NAL unit) for a decoder, drops a picture that
lost a packet (sequence gap) and counts what it could not use.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

RTP_VERSION = 2
PAYLOAD_TYPE_H264 = 96
CLOCK_RATE_HZ = 90_000
_HEADER = struct.Struct("!BBHII")
_FU_A = 28
_STAP_A = 24
_START_CODE = b"\0\0\0\1"


def split_annex_b(payload: bytes) -> list[bytes]:
    """The NAL units of an Annex-B byte stream, without their start codes."""
    units: list[bytes] = []
    starts: list[tuple[int, int]] = []
    i = payload.find(b"\0\0\1")
    while i >= 0:
        starts.append((i - 1 if i > 0 and payload[i - 1] == 0 else i, i + 3))
        i = payload.find(b"\0\0\1", i + 3)
    for n, (_, begin) in enumerate(starts):
        end = starts[n + 1][0] if n + 1 < len(starts) else len(payload)
        if end > begin:
            units.append(payload[begin:end])
    return units


class RtpPacketizer:
    """Turns access units (Annex-B bytes) into RTP packets of at most `mtu_bytes`.

    ssrc: the stream's source id. The sequence number starts at `first_sequence`.
    """

    def __init__(self, *, ssrc: int = 0x5C0FF1E5, mtu_bytes: int = 1200, first_sequence: int = 0):
        if not 64 <= mtu_bytes <= 65000:
            raise ValueError(f"mtu_bytes must be in 64..65000, got {mtu_bytes}")
        self._ssrc = ssrc & 0xFFFFFFFF
        self._mtu = mtu_bytes
        self._sequence = first_sequence & 0xFFFF

    def packetize(self, access_unit: bytes, time_s: float) -> list[bytes]:
        """The packets of one picture captured at `time_s` (seconds, any origin)."""
        timestamp = round(time_s * CLOCK_RATE_HZ) & 0xFFFFFFFF
        payloads: list[bytes] = []
        room = self._mtu - _HEADER.size
        for nal in split_annex_b(access_unit):
            if len(nal) <= room:
                payloads.append(nal)
                continue
            indicator = (nal[0] & 0xE0) | _FU_A
            kind = nal[0] & 0x1F
            body = nal[1:]
            chunk = room - 2
            for offset in range(0, len(body), chunk):
                start = 0x80 if offset == 0 else 0
                end = 0x40 if offset + chunk >= len(body) else 0
                payloads.append(
                    bytes((indicator, start | end | kind)) + body[offset : offset + chunk]
                )
        packets = []
        for n, payload in enumerate(payloads):
            marker = 0x80 if n == len(payloads) - 1 else 0
            header = _HEADER.pack(
                RTP_VERSION << 6, marker | PAYLOAD_TYPE_H264, self._sequence, timestamp, self._ssrc
            )
            self._sequence = (self._sequence + 1) & 0xFFFF
            packets.append(header + payload)
        return packets


@dataclass(frozen=True, slots=True)
class AccessUnit:
    """One rebuilt picture: Annex-B bytes and its RTP timestamp (90 kHz ticks)."""

    payload: bytes
    timestamp: int


class RtpDepacketizer:
    """Rebuilds H.264 access units from RTP packets, in arrival order.

    `feed(packet)` returns the pictures the packet completed (at the marker bit, or when
    a packet of a newer timestamp arrives). Packets that are not RTP/H.264 are counted
    in `bad_packets`; a picture with a lost packet is dropped and counted in
    `lost_pictures`. It never raises on packet content.
    """

    def __init__(self) -> None:
        self._timestamp: int | None = None
        self._parts: list[bytes] = []
        self._fragment: bytearray | None = None
        self._broken = False
        self._next_sequence: int | None = None
        self.bad_packets = 0
        self.lost_pictures = 0
        self.packets = 0

    def feed(self, packet: bytes) -> list[AccessUnit]:
        if len(packet) < _HEADER.size + 1:
            self.bad_packets += 1
            return []
        first, second, sequence, timestamp, _ = _HEADER.unpack_from(packet)
        if first >> 6 != RTP_VERSION:
            self.bad_packets += 1
            return []
        offset = _HEADER.size + 4 * (first & 0x0F)
        if first & 0x10:  # header extension: skip it
            if len(packet) < offset + 4:
                self.bad_packets += 1
                return []
            offset += 4 + 4 * struct.unpack_from("!H", packet, offset + 2)[0]
        end = len(packet)
        if first & 0x20:  # padding: the last byte says how much
            end -= packet[-1]
        if offset >= end:
            self.bad_packets += 1
            return []
        self.packets += 1
        done: list[AccessUnit] = []
        if self._timestamp is not None and timestamp != self._timestamp:
            done += self._finish()  # the previous picture's marker was lost
        if self._next_sequence is not None and sequence != self._next_sequence:
            self._broken = True
        self._next_sequence = (sequence + 1) & 0xFFFF
        self._timestamp = timestamp
        self._add(packet[offset:end])
        if second & 0x80:
            done += self._finish()
        return done

    def _add(self, payload: bytes) -> None:
        kind = payload[0] & 0x1F
        if kind == _FU_A:
            if len(payload) < 2:
                self._broken = True
                return
            header = payload[1]
            if header & 0x80:
                self._fragment = bytearray(((payload[0] & 0xE0) | (header & 0x1F),))
            if self._fragment is None:
                self._broken = True  # a middle without its start
                return
            self._fragment += payload[2:]
            if header & 0x40:
                self._parts.append(bytes(self._fragment))
                self._fragment = None
        elif kind == _STAP_A:
            at = 1
            while at + 2 <= len(payload):
                (size,) = struct.unpack_from("!H", payload, at)
                at += 2
                if size == 0 or at + size > len(payload):
                    self._broken = True
                    return
                self._parts.append(payload[at : at + size])
                at += size
        elif 1 <= kind <= 23:
            self._parts.append(payload)
        else:
            self._broken = True

    def _finish(self) -> list[AccessUnit]:
        parts, broken, timestamp = self._parts, self._broken, self._timestamp
        if self._fragment is not None:
            broken = True
        self._parts, self._fragment, self._broken, self._timestamp = [], None, False, None
        if not parts:
            return []
        if broken:
            self.lost_pictures += 1
            return []
        assert timestamp is not None
        return [AccessUnit(b"".join(_START_CODE + p for p in parts), timestamp)]


def sdp_for(port: int, host: str = "127.0.0.1") -> str:
    """An SDP description of the stream (for players such as ffplay or VLC)."""
    return (
        f"v=0\r\no=- 0 0 IN IP4 {host}\r\ns=sketchpilot\r\nc=IN IP4 {host}\r\nt=0 0\r\n"
        f"m=video {port} RTP/AVP {PAYLOAD_TYPE_H264}\r\n"
        f"a=rtpmap:{PAYLOAD_TYPE_H264} H264/{CLOCK_RATE_HZ}\r\n"
        f"a=fmtp:{PAYLOAD_TYPE_H264} packetization-mode=1\r\n"
    )
