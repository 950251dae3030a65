#!/usr/bin/env python3
"""Independent MAVLink v2 frames for tests/unit/mavlink/test_mavlink.cpp.

Written from the published definitions only (mavlink.io "Serialization" and common.xml /
minimal.xml), sharing no code with src/mavlink: CRC-16/MCRF4XX (X.25), CRC_EXTRA computed from
the message's field list, fields reordered by size (base fields only; extensions stay in XML
order after them), trailing zero bytes of the payload dropped (the first byte always kept).
Run it and paste its output into the test: python3 tests/unit/mavlink/reference_frames.py
"""
import struct

def x25(data, crc=0xFFFF):
    for b in data:
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc

SIZES = {"uint8_t": 1, "uint16_t": 2, "uint32_t": 4, "float": 4}

# (type, name, array length or 0) in XML order; "ext" marks the <extensions/> boundary.
HEARTBEAT = ("HEARTBEAT", 0, [("uint8_t", "type", 0), ("uint8_t", "autopilot", 0),
                              ("uint8_t", "base_mode", 0), ("uint32_t", "custom_mode", 0),
                              ("uint8_t", "system_status", 0), ("uint8_t", "mavlink_version", 0)], [])
DISTANCE_SENSOR = ("DISTANCE_SENSOR", 132,
                   [("uint32_t", "time_boot_ms", 0), ("uint16_t", "min_distance", 0),
                    ("uint16_t", "max_distance", 0), ("uint16_t", "current_distance", 0),
                    ("uint8_t", "type", 0), ("uint8_t", "id", 0), ("uint8_t", "orientation", 0),
                    ("uint8_t", "covariance", 0)],
                   [("float", "horizontal_fov", 0), ("float", "vertical_fov", 0),
                    ("float", "quaternion", 4), ("uint8_t", "signal_quality", 0)])
ATTITUDE = ("ATTITUDE", 30, [("uint32_t", "time_boot_ms", 0), ("float", "roll", 0), ("float", "pitch", 0),
                             ("float", "yaw", 0), ("float", "rollspeed", 0), ("float", "pitchspeed", 0),
                             ("float", "yawspeed", 0)], [])

def wire_order(base):
    # stable sort by element size, largest first
    return sorted(base, key=lambda f: -SIZES[f[0]])

def crc_extra(msg):
    name, _, base, _ = msg
    crc = x25((name + " ").encode())
    for t, n, arr in wire_order(base):
        crc = x25((t + " ").encode(), crc)
        crc = x25((n + " ").encode(), crc)
        if arr:
            crc = x25(bytes([arr]), crc)
    return (crc & 0xFF) ^ (crc >> 8)

FMT = {"uint8_t": "B", "uint16_t": "H", "uint32_t": "I", "float": "f"}

def payload(msg, values):
    _, _, base, ext = msg
    out = b""
    for t, n, arr in wire_order(base) + ext:
        v = values.get(n, [0] * arr if arr else 0)
        out += struct.pack("<" + (FMT[t] * arr if arr else FMT[t]), *(v if arr else [v]))
    return out

def frame(msg, values, seq, sysid, compid):
    _, msgid, _, _ = msg
    p = payload(msg, values)
    while len(p) > 1 and p[-1] == 0:
        p = p[:-1]
    header = bytes([len(p), 0, 0, seq, sysid, compid]) + struct.pack("<I", msgid)[:3]
    crc = x25(bytes([crc_extra(msg)]), x25(header + p))
    return bytes([0xFD]) + header + p + struct.pack("<H", crc)

def show(label, b):
    print("// " + label + " (" + str(len(b)) + " bytes)")
    print("  " + ", ".join("0x%02x" % x for x in b))

if __name__ == "__main__":
    print("// CRC_EXTRA: HEARTBEAT %d, DISTANCE_SENSOR %d, ATTITUDE %d" %
          (crc_extra(HEARTBEAT), crc_extra(DISTANCE_SENSOR), crc_extra(ATTITUDE)))
    print("// x25(b'123456789') = 0x%04x" % x25(b"123456789"))
    show("HEARTBEAT seq 0, sys 1, comp 158: type 18 (onboard controller), autopilot 8 (invalid), "
         "base_mode 0, custom_mode 0, status 4 (active), version 3",
         frame(HEARTBEAT, dict(type=18, autopilot=8, base_mode=0, custom_mode=0, system_status=4,
                               mavlink_version=3), 0, 1, 158))
    show("DISTANCE_SENSOR seq 7, sys 1, comp 158: t 123456 ms, min 100, max 65535, current 3012 cm, "
         "type 4 (unknown), id 0, orientation 25 (pitch 270), covariance 255, fov 0, q 0, signal 87 %",
         frame(DISTANCE_SENSOR, dict(time_boot_ms=123456, min_distance=100, max_distance=65535,
                                     current_distance=3012, type=4, id=0, orientation=25,
                                     covariance=255, signal_quality=87), 7, 1, 158))
    show("DISTANCE_SENSOR seq 255, sys 42, comp 1: t 0, min 0, max 2000, current 1500, type 4, id 0, "
         "orientation 25, covariance 0, signal 0 (extensions all zero: truncated)",
         frame(DISTANCE_SENSOR, dict(time_boot_ms=0, min_distance=0, max_distance=2000,
                                     current_distance=1500, type=4, id=0, orientation=25,
                                     covariance=0, signal_quality=0), 255, 42, 1))
    show("ATTITUDE seq 3, sys 1, comp 1: t 5000 ms, roll 0.1, pitch -0.05, yaw 1.5 rad, rates 0.01, "
         "-0.02, 0.03 rad/s",
         frame(ATTITUDE, dict(time_boot_ms=5000, roll=0.1, pitch=-0.05, yaw=1.5, rollspeed=0.01,
                              pitchspeed=-0.02, yawspeed=0.03), 3, 1, 1))
