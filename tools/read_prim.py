#!/usr/bin/env python3
"""An independent reader for `.prim` v1.0 and v1.1 files, written from spec/prim-format.md alone.

Standard library only (struct, zlib, json). It decodes a file, checks every rule of spec §8,
and prints the same summary as `prim info --json` (without the path):

    python3 tools/read_prim.py FILE...          # one JSON summary per line; exit 1 if any is invalid

An invalid file prints {"error": {"section": "§8.x", "byte": N, "message": ...}} instead.
"""

import json
import math
import re
import struct
import sys
import zlib

MAGIC = bytes([0x89, 0x50, 0x52, 0x49, 0x4D, 0x0D, 0x0A, 0x1A])  # §2.1
HEADER_SIZE = 40  # §2
ENTRY_SIZE = 28  # §3
RECORD_SIZE = 45  # §4.1
KNOWN_MINOR = 1  # §8.4: this reader knows 1.0 and 1.1
MAX_RECORD_SIZE = 1024  # §10
MAX_CHUNKS = 64  # §10
MAX_PRIMITIVES = 1_000_000  # §10: this reader's limit
EPS_MIN, EPS_MAX = 0.001, 8.0  # §4.4
TYPE_NAMES = [  # §4.2
    "superquadric", "cuboid", "superelliptic_cylinder", "star_prism", "rectangular_dome",
    "superellipsoid", "round_star", "pinched_rectangle", "pinched_ellipse", "star",
]
REQUIRED = {b"RECS": True, b"RECZ": True, b"RECH": True, b"RECQ": True, b"META": False, b"NAME": False, b"SUBT": True}  # §3.2
RECORDS = {b"RECS": "plain", b"RECZ": "deflate", b"RECH": "f16", b"RECQ": "quantized"}  # §3.2, §11
RECQ_HEADER = 28  # §7.6
HALF_RECORD_SIZE = 23  # §7.4
KEY_RE = re.compile(rb"^[A-Za-z0-9._-]{1,255}$")  # §7.2
JSON_NUMBER = re.compile(r"^-?(0|[1-9][0-9]*)(\.[0-9]+)?([eE][+-]?[0-9]+)?$")  # §8.18


class Invalid(Exception):
    """A broken rule of spec §8, at a byte offset."""

    def __init__(self, section, byte, message):
        super().__init__(f"byte {byte} ({section}): {message}")
        self.section, self.byte, self.message = section, byte, message


def f32_class(e):
    """§5.1: Low 0 for (0, 0.5), Mid 1 for [0.5, 2], High 2 above."""
    return 0 if e < 0.5 else (1 if e <= 2.0 else 2)


def check_record(values, at, half=False):
    """§8.10-§8.14 on one record's 12 values; `at` is the record's file offset. Returns findings."""
    code, floats = values[0], values[1:]
    found = []
    width = 2 if half else 4  # §4.1 f32 fields, §7.4 f16 fields
    if code > 9:
        found.append(Invalid("§8.14", at, f"type code {code} is not 0-9"))
    for i, v in enumerate(floats):
        if not math.isfinite(v):
            found.append(Invalid("§8.10", at + 1 + width * i, f"value {v} is not finite"))
    for i in range(3):
        if math.isfinite(floats[i]) and floats[i] <= 0:
            found.append(Invalid("§8.11", at + 1 + width * i, "semi-axis not positive"))
    for i in range(2):
        e = floats[3 + i]
        if not math.isfinite(e):
            continue
        # The bounds are f32 constants: compare as f32 (0.001 is not exact).
        lo = struct.unpack("<f", struct.pack("<f", EPS_MIN))[0]
        if not (lo <= e <= EPS_MAX):
            found.append(Invalid("§8.12", at + 1 + width * (3 + i), f"eps{i + 1} = {e} outside bounds"))
        elif 1 <= code <= 9:
            z_class, xy_class = (code - 1) // 3, (code - 1) % 3  # §5.3
            want = z_class if i == 0 else xy_class
            if f32_class(e) != want:
                found.append(Invalid("§8.13", at + 1 + width * (3 + i), f"eps{i + 1} = {e} not in the type's class"))
    return found


def rotation(rx, ry, rz):
    """§6: R = Rz(rz)·Ry(ry)·Rx(rx)."""
    sx, cx, sy, cy, sz, cz = math.sin(rx), math.cos(rx), math.sin(ry), math.cos(ry), math.sin(rz), math.cos(rz)
    return [
        [cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
        [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
        [-sy, cy * sx, cy * cx],
    ]


def read(data):
    """Decodes and validates a whole file; returns the summary dict or raises Invalid."""
    n = len(data)
    # §8.1 magic, §8.4 version (before the CRC), §8.2 header length, §8.3 header CRC.
    if data[: min(n, 8)] != MAGIC[: min(n, 8)]:
        raise Invalid("§8.1", 0, "bad magic")
    if n < 12:
        raise Invalid("§8.2", 0, "truncated header")
    major, minor = struct.unpack_from("<HH", data, 8)
    if major != 1 or minor > KNOWN_MINOR:
        raise Invalid("§8.4", 8, f"unsupported version {major}.{minor}")
    if n < HEADER_SIZE:
        raise Invalid("§8.2", 0, "truncated header")
    flags, record_size, chunk_count, reserved, count, table_crc, header_crc = struct.unpack_from(
        "<IHHIQII", data, 12
    )
    if zlib.crc32(data[:36]) != header_crc:
        raise Invalid("§8.3", 36, "header_crc mismatch")
    if flags != 0:
        raise Invalid("§8.5", 12, "flags not 0")
    if reserved != 0:
        raise Invalid("§8.5", 20, "reserved not 0")
    if record_size < RECORD_SIZE:
        raise Invalid("§8.5", 16, "record_size < 45")
    if record_size > MAX_RECORD_SIZE:
        raise Invalid("§8.6", 16, "record_size > 1024")
    if not 1 <= chunk_count <= MAX_CHUNKS:
        raise Invalid("§8.6", 18, "chunk_count not 1-64")
    if count > MAX_PRIMITIVES:
        raise Invalid("§8.6", 24, f"primitive_count {count} over this reader's limit")
    # §3 chunk table: §8.2, §8.3, §8.5, §8.7, §8.9.
    table_end = HEADER_SIZE + ENTRY_SIZE * chunk_count
    if n < table_end:
        raise Invalid("§8.2", HEADER_SIZE, "truncated chunk table")
    if zlib.crc32(data[HEADER_SIZE:table_end]) != table_crc:
        raise Invalid("§8.3", 32, "table_crc mismatch")
    chunks = []
    expected = table_end
    for i in range(chunk_count):
        at = HEADER_SIZE + ENTRY_SIZE * i
        tag = data[at : at + 4]
        cflags, offset, length, crc = struct.unpack_from("<IQQI", data, at + 4)
        if cflags & ~1:
            raise Invalid("§8.5", at + 4, "reserved chunk flag bits set")
        if offset != expected:
            raise Invalid("§8.7", at + 8, "chunk not contiguous")
        if offset + length > n:
            raise Invalid("§8.2", offset, "chunk runs past the end of the file")
        expected = offset + length
        chunks.append((at, tag, bool(cflags & 1), offset, length, crc))
    if expected != n:
        raise Invalid("§8.7", expected, "bytes after the last chunk")
    seen = set()
    for at, tag, required, *_ in chunks:
        if tag not in REQUIRED:
            if required:
                raise Invalid("§8.9", at, f"unknown required chunk {tag!r}")
            continue
        if REQUIRED[tag] != required:
            raise Invalid("§8.9", at + 4, f"chunk {tag!r} has the wrong required bit")
        kind = b"REC" if tag in RECORDS else tag
        if kind in seen:
            raise Invalid("§8.9", at, f"chunk {tag!r} repeated")
        seen.add(kind)
    if b"REC" not in seen:
        raise Invalid("§8.9", HEADER_SIZE, "no record chunk")

    # Collected rules: §8.8, §8.15, §8.10-§8.14, §8.16-§8.18. Report the first in file order.
    findings = []
    for at, tag, required, offset, length, crc in chunks:
        if zlib.crc32(data[offset : offset + length]) != crc:
            findings.append(Invalid("§8.8", offset, f"chunk {tag!r} crc mismatch"))
    records, metadata, names, storage = [], {}, [None] * count, None
    roles = [0] * count  # §7.5: without SUBT every primitive is positive
    for at, tag, required, offset, length, crc in chunks:
        body = data[offset : offset + length]
        if tag == b"RECQ":
            storage = RECORDS[tag]
            try:
                decoded = read_recq(body, offset, count, minor)
            except Invalid as e:
                findings.append(e)
                decoded = []
            for values in decoded:
                problems = check_record(values, offset)
                for p in problems:
                    p.byte = offset  # §8: RECQ findings name the chunk's data
                findings.extend(problems)
                records.append(values)
        elif tag in RECORDS:
            storage = RECORDS[tag]
            compressed = tag == b"RECZ"
            stride = HALF_RECORD_SIZE if tag == b"RECH" else record_size
            want = count * stride
            raw = None
            if tag != b"RECZ":
                if length != want:
                    findings.append(Invalid("§8.15", at + 16, f"{tag!r} length != count * record size"))
                else:
                    raw = body
            else:
                try:
                    d = zlib.decompressobj()
                    raw = d.decompress(body, want + 1)
                    if len(raw) != want or not d.eof or d.unused_data or d.unconsumed_tail:
                        findings.append(Invalid("§8.15", offset, "RECZ does not inflate to count * record_size"))
                        raw = None
                except zlib.error as e:
                    findings.append(Invalid("§8.15", offset, f"RECZ corrupt: {e}"))
                    raw = None
            if raw is not None:
                for i in range(count):
                    values = struct.unpack_from("<B11e" if tag == b"RECH" else "<B11f", raw, i * stride)
                    rec_at = offset if compressed else offset + i * stride
                    problems = check_record(values, rec_at, half=tag == b"RECH")
                    if compressed:
                        for p in problems:
                            p.byte = offset
                    findings.extend(problems)
                    records.append(values)
        elif tag == b"META":
            metadata = read_meta(body, offset, findings)
        elif tag == b"NAME":
            names = read_names(body, offset, count, findings) or names
        elif tag == b"SUBT":
            roles = read_roles(body, at, offset, minor, count, findings) or roles
    if findings:
        raise findings[0]

    counts = {name: 0 for name in TYPE_NAMES}
    lo, hi = [math.inf] * 3, [-math.inf] * 3
    for code, a, b, c, e1, e2, tx, ty, tz, rx, ry, rz in records:
        counts[TYPE_NAMES[code]] += 1
        r = rotation(rx, ry, rz)  # §5.5: conservative box of the rotated local box
        for i, t in enumerate((tx, ty, tz)):
            ext = abs(r[i][0]) * a + abs(r[i][1]) * b + abs(r[i][2]) * c
            lo[i], hi[i] = min(lo[i], t - ext), max(hi[i], t + ext)
    return {
        "bytes": n,
        "version": f"{major}.{minor}",
        "records": storage,
        "primitive_count": count,
        "counts": counts,
        "bounding_box": {"min": lo, "max": hi} if records else None,
        "named": sum(1 for x in names if x),
        "negative": sum(roles),
        "metadata": metadata,
    }


def read_roles(body, at, base, minor, count, findings):
    """§7.5 and rules §8.20 (the file declares 1.1), §8.19 (one role byte 0 or 1 per record)."""
    start = len(findings)
    if minor < 1:
        findings.append(Invalid("§8.20", 10, "SUBT in a file that declares version 1.0"))
    if len(body) != count:
        findings.append(Invalid("§8.19", at + 16, "SUBT length != primitive_count"))
        return None
    for i, b in enumerate(body):
        if b > 1:
            findings.append(Invalid("§8.19", base + i, f"role byte {b} of primitive {i} is not 0 or 1"))
    return None if len(findings) > start else list(body)


def f32(x):
    """Rounds a float to the nearest f32 (ties to even), as a float."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def read_recq(body, base, count, minor):
    """§7.6 and rules §8.25, §8.26: the decoded records (type code + 11 values)."""
    if minor < 1:
        raise Invalid("§8.25", 10, "RECQ needs version 1.1")
    if len(body) < RECQ_HEADER:
        raise Invalid("§8.25", base, "RECQ shorter than its header")
    coding, s, e, p, r = body[0], body[1], body[2], body[3], body[4]
    if coding > 1:
        raise Invalid("§8.25", base, "coding not 0 or 1")
    for i, bits in enumerate((s, e, p, r)):
        if not 1 <= bits <= 24:
            raise Invalid("§8.25", base + 1 + i, "bit width not 1-24")
    for i in range(5, 8):
        if body[i] != 0:
            raise Invalid("§8.25", base + i, "reserved byte not 0")
    size_max, ox, oy, oz, span = struct.unpack_from("<5f", body, 8)
    if not (math.isfinite(size_max) and size_max > 0):
        raise Invalid("§8.25", base + 8, "size_max not finite and > 0")
    for i, o in enumerate((ox, oy, oz)):
        if not math.isfinite(o):
            raise Invalid("§8.25", base + 12 + 4 * i, "origin not finite")
    if not (math.isfinite(span) and span >= 0):
        raise Invalid("§8.25", base + 24, "span not finite and >= 0")
    widths = [4, s, s, s, e, e, p, p, p, r, r, r]
    nbits = count * sum(widths)
    want = (nbits + 7) // 8
    payload = body[RECQ_HEADER:]
    if coding == 1:
        try:
            d = zlib.decompressobj()
            packed = d.decompress(payload, want + 1)
        except zlib.error as err:
            raise Invalid("§8.26", base + RECQ_HEADER, f"RECQ payload corrupt: {err}")
        if len(packed) != want or not d.eof or d.unused_data or d.unconsumed_tail:
            raise Invalid("§8.26", base + RECQ_HEADER, "RECQ payload does not inflate to the packed size")
    else:
        packed = payload
        if len(packed) != want:
            raise Invalid("§8.26", base + RECQ_HEADER, "RECQ payload is not the packed size")
    if nbits % 8 and packed[-1] >> (nbits % 8):
        raise Invalid("§8.26", base + RECQ_HEADER, "padding bits not 0")

    def code(k, bits):
        # Bit k of the stream is bit k % 8 of byte k // 8, least significant bit first.
        window = int.from_bytes(packed[k // 8 : k // 8 + 5], "little")
        return (window >> (k % 8)) & ((1 << bits) - 1)

    columns, at = [], 0
    for bits in widths:
        columns.append([code(at + i * bits, bits) for i in range(count)])
        at += count * bits
    ms, me, mp = (1 << s) - 1, (1 << e) - 1, (1 << p) - 1
    origin = (ox, oy, oz)
    out = []
    for i in range(count):
        q = [col[i] for col in columns]
        sizes = [f32(q[1 + k] * size_max / ms) for k in range(3)]
        eps = [f32(0.001 + q[4 + k] * 7.999 / me) for k in range(2)]
        pos = [f32(origin[k] + q[6 + k] * span / mp) for k in range(3)]
        ang = [f32(-math.pi + q[9 + k] * (2 * math.pi) / (1 << r)) for k in range(3)]
        out.append(tuple([q[0]] + sizes + eps + pos + ang))
    return out


def read_meta(body, base, findings):
    """§7.2 and rules §8.16, §8.18."""
    out = {}
    if len(body) < 4:
        findings.append(Invalid("§8.16", base, "META too short"))
        return out
    (entries,) = struct.unpack_from("<I", body, 0)
    if entries > 4096:
        findings.append(Invalid("§8.16", base, "too many entries"))
        return out
    pos, prev = 4, None
    for _ in range(entries):
        entry_at = base + pos
        if pos + 2 > len(body):
            findings.append(Invalid("§8.16", entry_at, "key past end"))
            return out
        (klen,) = struct.unpack_from("<H", body, pos)
        key = body[pos + 2 : pos + 2 + klen]
        if pos + 2 + klen > len(body):
            findings.append(Invalid("§8.16", entry_at, "key past end"))
            return out
        pos += 2 + klen
        value_at = base + pos
        if pos + 4 > len(body):
            findings.append(Invalid("§8.16", value_at, "value past end"))
            return out
        (vlen,) = struct.unpack_from("<I", body, pos)
        if pos + 4 + vlen > len(body):
            findings.append(Invalid("§8.16", value_at, "value past end"))
            return out
        value = body[pos + 4 : pos + 4 + vlen]
        pos += 4 + vlen
        if prev is not None and key <= prev:
            findings.append(Invalid("§8.16", entry_at, "keys not ascending"))
            continue
        prev = key
        if not KEY_RE.match(key):
            findings.append(Invalid("§8.16", entry_at, "bad key"))
            continue
        try:
            text = value.decode("utf-8")
        except UnicodeDecodeError:
            findings.append(Invalid("§8.16", value_at, "value not UTF-8"))
            continue
        if vlen > 65535:
            findings.append(Invalid("§8.16", entry_at, "value too long"))
            continue
        k = key.decode("ascii")
        if k == "source.sha256" and not re.fullmatch(r"[0-9a-f]{64}", text):
            findings.append(Invalid("§8.18", value_at, "source.sha256 not 64 lower-case hex digits"))
            continue
        if k.startswith("fidelity.") and not (JSON_NUMBER.match(text) and math.isfinite(float(text))):
            findings.append(Invalid("§8.18", value_at, f"{k} not a number"))
            continue
        out[k] = text
    if pos != len(body):
        findings.append(Invalid("§8.16", base + pos, "bytes after the last entry"))
    return out


def read_names(body, base, count, findings):
    """§7.3 and rule §8.17."""
    if len(body) < 4:
        findings.append(Invalid("§8.17", base, "NAME too short"))
        return None
    (n,) = struct.unpack_from("<I", body, 0)
    if n != count:
        findings.append(Invalid("§8.17", base, "name_count != primitive_count"))
        return None
    names, pos = [], 4
    for _ in range(n):
        at = base + pos
        if pos + 2 > len(body):
            findings.append(Invalid("§8.17", at, "name past end"))
            return None
        (ln,) = struct.unpack_from("<H", body, pos)
        if pos + 2 + ln > len(body):
            findings.append(Invalid("§8.17", at, "name past end"))
            return None
        raw = body[pos + 2 : pos + 2 + ln]
        pos += 2 + ln
        try:
            name = raw.decode("utf-8")
        except UnicodeDecodeError:
            findings.append(Invalid("§8.17", at, "name not UTF-8"))
            names.append(None)
            continue
        if ln > 255:
            findings.append(Invalid("§8.17", at, "name too long"))
        names.append(name or None)
    if pos != len(body):
        findings.append(Invalid("§8.17", base + pos, "bytes after the last name"))
    return names


def main(argv):
    bad = False
    for path in argv:
        with open(path, "rb") as f:
            data = f.read()
        try:
            out = read(data)
        except Invalid as e:
            bad = True
            out = {"error": {"section": e.section, "byte": e.byte, "message": e.message}}
        print(json.dumps(out, ensure_ascii=False, sort_keys=True))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
