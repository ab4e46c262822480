#!/usr/bin/env python3
"""fake_iiod.py - a loopback IIO device that speaks libiio 0.24's iiod protocol.

    fake_iiod.py --channels N --data FILE | --wav FILE.wav [--format le|be] [--rates LIST]
                 [--scale MV] [--realtime] [--loop] [--rewind] [--drop-at FRAME [--down SECS]]
                 [--stall-at FRAME --stall-for SECS] [--silent-down]
                 [--scale-after MV] [--channels-after N]

Serves one device, "cf_axi_adc" (an NI-9234-like 24-bit ADC), with input
channels voltage0..N-1, on 127.0.0.1 at an ephemeral port, which it prints
on its first line of output. FILE holds the samples: interleaved little-
endian int32 values of 24 bits, N per frame; they are streamed in order
through READBUF, in the scan format le:s24/32>>0 (or be:s24/32>>8 with
--format be), and after the last frame the device sends nothing more (a
stalled device). --wav reads a PCM WAV instead (16, 24 or 32 bits, any
channel count; its full scale is the device's, 2^23 counts = 5 V at the
default --scale), so a recording can be played as a device: --channels
then defaults to the file's. sampling_frequency rounds a write to the nearest rate of
--rates and reads back what it chose. Written from the protocol description
(legacy ASCII iiod protocol); it binds 127.0.0.1 only.

--realtime paces the stream at the sample rate, as a device does (after an
outage it goes on from the frame it had reached); --loop starts the data
again after its last frame, for as long as it is read; --rewind starts it
again at each buffer opened (each session, or the idle level, sees the
recording from its start: a rehearsal, not a device). Faults, each once:
--drop-at closes the connection in the middle of the buffer that holds that
frame (whose frames are lost), then refuses connections for --down seconds,
as a restarting iiod does; --stall-at stops answering, in the buffer that
holds that frame, for --stall-for seconds (the buffer is lost).
--silent-down: while down, connections are accepted and never answered
(a host that hangs) instead of refused. After the restart, --scale-after
gives the channels another scale, and --channels-after lists only that
many channels (a device that no longer fits).
"""
import argparse
import socket
import wave
import struct
import sys
import threading
import time

DTD = ('<!DOCTYPE context ['
       '<!ELEMENT context (device | context-attribute)*>'
       '<!ELEMENT context-attribute EMPTY>'
       '<!ELEMENT device (channel | attribute | debug-attribute | buffer-attribute)*>'
       '<!ELEMENT channel (scan-element?, attribute*)>'
       '<!ELEMENT attribute EMPTY>'
       '<!ELEMENT scan-element EMPTY>'
       '<!ELEMENT debug-attribute EMPTY>'
       '<!ELEMENT buffer-attribute EMPTY>'
       '<!ATTLIST context name CDATA #REQUIRED version-major CDATA #REQUIRED '
       'version-minor CDATA #REQUIRED version-git CDATA #REQUIRED description CDATA #IMPLIED>'
       '<!ATTLIST context-attribute name CDATA #REQUIRED value CDATA #REQUIRED>'
       '<!ATTLIST device id CDATA #REQUIRED name CDATA #IMPLIED label CDATA #IMPLIED>'
       '<!ATTLIST channel id CDATA #REQUIRED type (input|output) #REQUIRED name CDATA #IMPLIED>'
       '<!ATTLIST scan-element index CDATA #REQUIRED format CDATA #REQUIRED scale CDATA #IMPLIED>'
       '<!ATTLIST attribute name CDATA #REQUIRED filename CDATA #IMPLIED>'
       '<!ATTLIST debug-attribute name CDATA #REQUIRED>'
       '<!ATTLIST buffer-attribute name CDATA #REQUIRED>'
       ']>')

SCALE = "0.00059604644775390625"   # mV per LSB: 5 V over 2^23, exact in binary


class Device:
    def __init__(self, nch, data, fmt, rates, a):
        self.scale = a.scale
        self.realtime = a.realtime
        self.loop = a.loop
        self.rewind = a.rewind            # each OPEN plays the data from its start
        self.drop_at, self.down = a.drop_at, a.down
        self.stall_at, self.stall_for = a.stall_at, a.stall_for
        self.next_due = None          # realtime: when the next buffer is due
        self.silent = a.silent_down
        self.mute_until = 0.0         # connections before this time get no answer
        self.scale_after, self.channels_after = a.scale_after, a.channels_after
        self.listed = nch             # channels the device describes
        self.restart = threading.Event()
        self.nch = nch
        self.data = data
        self.pos = 0                      # bytes of data streamed
        self.fmt = fmt
        self.rates = rates
        self.rate = rates[-1]
        self.lock = threading.Lock()

    def xml(self):
        fmt = "le:s24/32&gt;&gt;0" if self.fmt == "le" else "be:s24/32&gt;&gt;8"
        chans = "".join(
            '<channel id="voltage%d" type="input">'
            '<scan-element index="%d" format="%s" scale="%s" />'
            '<attribute name="scale" filename="in_voltage%d_scale" />'
            '<attribute name="offset" filename="in_voltage%d_offset" />'
            '<attribute name="raw" filename="in_voltage%d_raw" />'
            '</channel>' % (i, i, fmt, self.scale, i, i, i) for i in range(self.listed))
        return ('<?xml version="1.0" encoding="utf-8"?>' + DTD +
                '<context name="network" version-major="0" version-minor="24" '
                'version-git="fake000" description="impactd test device">'
                '<device id="iio:device0" name="cf_axi_adc">' + chans +
                '<attribute name="sampling_frequency" filename="sampling_frequency" />'
                '<attribute name="sampling_frequency_available" '
                'filename="sampling_frequency_available" />'
                '</device></context>')

    def fault(self, nbytes):
        """The fault in the next nbytes of the stream: "drop", "stall" or None (once each)."""
        first = self.pos // (4 * self.nch)
        last = (self.pos + nbytes) // (4 * self.nch)
        if self.drop_at is not None and first <= self.drop_at < last:
            self.drop_at = None
            return "drop"
        if self.stall_at is not None and first <= self.stall_at < last:
            self.stall_at = None
            return "stall"
        return None

    def pace(self, nbytes):
        """Realtime: wait until nbytes more of the stream have been sampled."""
        if not self.realtime:
            return
        now = time.monotonic()
        if self.next_due is None or self.next_due < now - 0.5:
            self.next_due = now           # the start, or after an outage
        time.sleep(max(0.0, self.next_due - now))
        self.next_due += nbytes / (4 * self.nch) / self.rate

    def frames(self, nbytes):
        """nbytes of samples in the device's scan format, or fewer at the end."""
        with self.lock:
            raw = self.data[self.pos:self.pos + nbytes]
            self.pos += len(raw)
            while self.loop and len(raw) < nbytes:      # wrap around
                self.pos = nbytes - len(raw)
                raw += self.data[:self.pos]
        if self.fmt == "le":
            return raw
        out = bytearray()
        for (v,) in struct.iter_unpack("<i", raw):
            out += struct.pack(">I", (v & 0xffffff) << 8)
        return bytes(out)


def serve(conn, dev):
    f = conn.makefile("rb")
    while time.monotonic() < dev.mute_until:   # a hung host: accepted, never answered
        time.sleep(0.05)

    def reply(text):
        conn.sendall(text.encode() if isinstance(text, str) else text)

    def value(v):
        b = v.encode()
        reply(b"%d\n" % len(b) + b + b"\n")

    try:
        while True:
            line = f.readline()
            if not line:
                return
            words = line.decode(errors="replace").strip().split()
            if not words:
                continue
            cmd = words[0]
            if cmd == "VERSION":
                reply("0.24.fake000\n")
            elif cmd == "TIMEOUT":
                reply("0\n")
            elif cmd == "PRINT":
                x = dev.xml().encode()
                reply(b"%d\n" % len(x) + x + b"\n")
            elif cmd in ("ZPRINT", "BINARY"):
                reply("-22\n")
            elif cmd == "READ":
                attr = words[-1]
                if len(words) == 5 and words[2] == "INPUT":
                    value(dev.scale if attr == "scale" else "0" if attr == "offset" else "0")
                elif attr == "sampling_frequency":
                    value(str(dev.rate))
                elif attr == "sampling_frequency_available":
                    value(" ".join(str(r) for r in dev.rates))
                else:
                    reply("-2\n")
            elif cmd == "WRITE":
                n = int(words[-1])
                payload = f.read(n).split(b"\0")[0].decode()
                if words[2] == "sampling_frequency":
                    want = float(payload)
                    dev.rate = min(dev.rates, key=lambda r: abs(r - want))
                reply("%d\n" % n)
            elif cmd == "OPEN":
                if dev.rewind:
                    with dev.lock:
                        dev.pos = 0
                        dev.next_due = None
                reply("0\n")
            elif cmd == "READBUF":
                n = int(words[2])
                with dev.lock:
                    fault = dev.fault(n)
                dev.pace(n)
                data = dev.frames(n)
                if not data:
                    threading.Event().wait()        # the end of the data: stall
                mask = (1 << dev.nch) - 1
                if fault == "drop":                 # half a buffer, then gone
                    reply(b"%d\n%08x\n" % (len(data), mask) + data[:len(data) // 2])
                    conn.shutdown(socket.SHUT_RDWR)
                    dev.restart.set()
                    return
                if fault == "stall":
                    time.sleep(dev.stall_for)
                    return
                reply(b"%d\n%08x\n" % (len(data), mask) + data)
            elif cmd in ("CLOSE", "GETTRIG", "SETTRIG", "SET"):
                reply("0\n")
            elif cmd == "EXIT":
                return
            else:
                reply("-22\n")
    except (BrokenPipeError, ConnectionResetError):
        pass
    finally:
        conn.close()


def wav_counts(path):
    """A PCM WAV as the device's counts: (channels, interleaved le int32 bytes)."""
    with wave.open(path, "rb") as w:
        nch, width, frames = w.getnchannels(), w.getsampwidth(), w.readframes(w.getnframes())
    if width not in (2, 3, 4):
        sys.exit("%s: %d-byte samples: a 16, 24 or 32-bit PCM WAV is needed" % (path, width))
    out = bytearray()
    for k in range(0, len(frames), width):
        v = int.from_bytes(frames[k:k + width], "little", signed=True)
        v = v << 8 if width == 2 else v >> 8 if width == 4 else v
        out += struct.pack("<i", v)
    return nch, bytes(out)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--channels", type=int)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--data")
    src.add_argument("--wav")
    ap.add_argument("--format", choices=["le", "be"], default="le")
    ap.add_argument("--rates", default="1652 12800 25600 51200")
    ap.add_argument("--scale", default=SCALE)
    ap.add_argument("--realtime", action="store_true")
    ap.add_argument("--loop", action="store_true")
    ap.add_argument("--rewind", action="store_true")
    ap.add_argument("--drop-at", type=int)
    ap.add_argument("--down", type=float, default=0.0)
    ap.add_argument("--stall-at", type=int)
    ap.add_argument("--stall-for", type=float, default=3.0)
    ap.add_argument("--silent-down", action="store_true")
    ap.add_argument("--scale-after")
    ap.add_argument("--channels-after", type=int)
    a = ap.parse_args()
    if a.wav:
        nch, data = wav_counts(a.wav)
        a.channels = a.channels or nch
        if a.channels != nch:
            sys.exit("%s: has %d channels, not %d" % (a.wav, nch, a.channels))
    else:
        if a.channels is None:
            sys.exit("--channels N is needed with --data")
        with open(a.data, "rb") as fh:
            data = fh.read()
    dev = Device(a.channels, data, a.format, [int(r) for r in a.rates.split()], a)
    port, srv = 0, None
    while True:
        if srv is None:
            srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            srv.bind(("127.0.0.1", port))
            srv.listen(4)
            srv.settimeout(0.05)
            if port == 0:
                port = srv.getsockname()[1]
                print(port, flush=True)
        while not dev.restart.is_set():
            try:
                conn, _ = srv.accept()
            except socket.timeout:
                continue
            conn.settimeout(None)
            threading.Thread(target=serve, args=(conn, dev), daemon=True).start()
        if dev.silent:                      # a restart that hangs whoever connects
            dev.mute_until = time.monotonic() + dev.down
        else:                               # a restart: nobody listens for a while
            srv.close()
            srv = None
            time.sleep(dev.down)
        if dev.scale_after:
            dev.scale = dev.scale_after
        if dev.channels_after is not None:
            dev.listed = dev.channels_after
        dev.restart.clear()

if __name__ == "__main__":
    sys.exit(main())
