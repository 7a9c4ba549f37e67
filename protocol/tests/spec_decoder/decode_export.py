#!/usr/bin/env python3
"""An independent reader of the RB2 export file, written from protocol/SPEC.md alone
(sections "Conventions", "Envelope" and "Export file"); it shares no code with rb2.

Usage: decode_export.py FILE  ->  prints JSON: version, the genesis header, every record's
(lab id, seq, kind code, time_ms, body length), the number of proofs and the board digest.
Exits non-zero, naming the offset, on anything the spec does not allow.
"""
import json
import struct
import sys


class SpecError(Exception):
    pass


class Reader:
    def __init__(self, buf, base=0):
        self.buf, self.pos, self.base = buf, 0, base

    def take(self, n, what):
        if self.pos + n > len(self.buf):
            raise SpecError(f"at byte {self.base + self.pos}: {what} is truncated")
        out = self.buf[self.pos:self.pos + n]
        self.pos += n
        return out

    def u8(self, what):
        return self.take(1, what)[0]

    def u16(self, what):
        return struct.unpack("<H", self.take(2, what))[0]

    def u32(self, what):
        return struct.unpack("<I", self.take(4, what))[0]

    def u64(self, what):
        return struct.unpack("<Q", self.take(8, what))[0]

    def bytes_(self, what):
        n = self.u32(what + " length")
        return self.take(n, what)

    def str_(self, what):
        return self.bytes_(what).decode("utf-8")

    def seq(self, what, each):
        return [each(self) for _ in range(self.u32(what + " count"))]


ENVELOPE_MAGIC = b"RB2REC\x00"
EXPORT_MAGIC = b"RB2LOG\x00"
KINDS = range(1, 10)


def envelope(raw, base):
    r = Reader(raw, base)
    if r.take(7, "the record magic") != ENVELOPE_MAGIC:
        raise SpecError(f"at byte {base}: not an RB2 record")
    version = r.u16("the record version")
    if version != 1:
        raise SpecError(f"at byte {base + 7}: record version {version}")
    federation = r.take(32, "federation_id").hex()
    lab = r.take(32, "lab_id").hex()
    seq = r.u64("seq")
    r.take(32, "prev")
    time_ms = r.u64("time_ms")
    kind = r.u8("kind")
    if kind not in KINDS:
        raise SpecError(f"at byte {base + r.pos - 1}: unknown kind {kind}")
    body = r.bytes_("body")
    r.take(64, "signature")
    if r.pos != len(raw):
        raise SpecError(f"at byte {base + r.pos}: trailing bytes after the signature")
    return {"federation": federation, "lab": lab, "seq": seq, "kind": kind,
            "time_ms": time_ms, "body_len": len(body)}


def decode(buf):
    r = Reader(buf)
    if r.take(7, "the export magic") != EXPORT_MAGIC:
        raise SpecError("at byte 0: not an rb2 export")
    version = r.u16("the export version")
    if version != 1:
        raise SpecError(f"at byte 7: export version {version}")

    def rec(rr):
        at = rr.pos + 4
        return envelope(rr.bytes_("a record"), at)

    genesis = rec(r)
    records = r.seq("records", rec)
    proofs = r.seq("proofs", lambda rr: rr.bytes_("a proof"))
    digest = r.str_("the board digest")
    if r.pos != len(buf):
        raise SpecError(f"at byte {r.pos}: trailing bytes after the digest")
    if genesis["kind"] != 1 or genesis["federation"] != "00" * 32:
        raise SpecError("the first record is not a genesis")
    keys = [(x["lab"], x["seq"]) for x in records]
    if keys != sorted(keys) or len(set(keys)) != len(keys):
        raise SpecError("records are not sorted by (lab, seq)")
    return {"version": version, "genesis": genesis, "records": records,
            "proofs": len(proofs), "digest": digest}


if __name__ == "__main__":
    try:
        with open(sys.argv[1], "rb") as f:
            data = f.read()
        if data[:7] != EXPORT_MAGIC:
            data = bytes.fromhex(data.decode("ascii").strip())
        print(json.dumps(decode(data)))
    except (SpecError, UnicodeDecodeError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
