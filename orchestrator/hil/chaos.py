"""Fault injection for ``comanip target --chaos SEED`` (hidden option): a target that misbehaves on purpose.

``Chaos`` reshapes the target's fresh STEP replies — drops, duplicates,
reorders and corrupts them — so that tests can show the bridge's link rides it
out (``tests/test_hil_bridge.py``).  Never part of a normal run.
"""

import math
import random
import struct

from comanip.hil_link import comanip_v1 as hp

__all__ = ["Chaos"]


class Chaos:
    """Fault injection toward the host: each fresh STEP reply is, with probability ``rate``, dropped,
    duplicated, or preceded by a stale or malformed datagram (one kind per reply, uniformly)."""

    KINDS = ("drop", "duplicate", "stale", "bad_magic", "bad_version", "bad_type", "bad_flags", "bad_length",
             "short", "oversized", "wrong_session", "bad_value", "unexpected")

    def __init__(self, seed, rate=0.05):
        self.rng = random.Random(seed)
        self.rate = rate
        self.injected = dict.fromkeys(self.KINDS, 0)
        self.previous = None

    def shape(self, reply, server):
        """The datagrams to send in place of ``reply`` (a fresh OUTPUT)."""
        previous, self.previous = self.previous, reply
        if self.rng.random() >= self.rate:
            return (reply,)
        kind = self.rng.choice(self.KINDS)
        if kind == "stale" and previous is None:
            kind = "duplicate"
        self.injected[kind] += 1
        r = reply
        _, _, _, _, _, session, _, ack = hp.HEADER.unpack_from(r, 0)
        fields = hp.STRUCTS[hp.OUTPUT].unpack(r)[8:]
        if kind == "drop":
            return ()
        if kind == "duplicate":
            return (r, r)
        if kind == "stale":  # the previous step's reply, as a new datagram: arrives out of order
            pf = hp.STRUCTS[hp.OUTPUT].unpack(previous)
            junk = server.reply(hp.OUTPUT, pf[5], pf[7], *pf[8:])
        elif kind == "bad_magic":
            junk = b"XMNP" + r[4:]
        elif kind == "bad_version":
            junk = r[:4] + bytes([hp.VERSION + 1]) + r[5:]
        elif kind == "bad_type":
            junk = r[:5] + bytes([99]) + r[6:]
        elif kind == "bad_flags":
            junk = r[:6] + b"\x00\x01" + r[8:]
        elif kind == "bad_length":
            junk = r[:8] + struct.pack("!I", len(r) + 8) + r[12:]
        elif kind == "short":
            junk = r[:12]
        elif kind == "oversized":
            junk = r + bytes(hp.MAX_DATAGRAM + 100 - len(r))
        elif kind == "wrong_session":
            junk = r[:12] + struct.pack("!I", session ^ 0x5A5A5A5A) + r[16:]
        elif kind == "bad_value":
            junk = server.reply(hp.OUTPUT, session, ack, fields[0], math.nan, *fields[2:])
        else:  # unexpected: a valid READY where an OUTPUT is due
            P = server.params
            junk = server.reply(hp.READY, session, ack, P.mode, P.p, P.h, P.T, P.T0, P.Phi)
        return (junk, r)
