#!/usr/bin/env python3
"""replay-seeds.py DIR - small WAV seeds for make fuzz-replay: 2 channels at
51.2 kHz, 16- and 24-bit PCM, an impulse that rings, one cut short."""
import math
import struct
import sys
import wave

out = sys.argv[1]
n = 4096
for bits in (16, 24):
    frames = bytearray()
    for k in range(n):
        t = (k - 300) / 51200.0
        v = 0.0 if k < 300 else 0.5 * math.exp(-60 * t) * math.sin(2 * math.pi * 1800 * t)
        for ch in range(2):
            x = int(v * (2 ** (bits - 1) - 1) * (1 if ch == 0 else 0.5))
            frames += struct.pack('<i', x)[: bits // 8]
    path = '%s/ring_%d.wav' % (out, bits)
    with wave.open(path, 'wb') as w:
        w.setnchannels(2)
        w.setsampwidth(bits // 8)
        w.setframerate(51200)
        w.writeframes(bytes(frames))
    data = open(path, 'rb').read()
    open('%s/ring_%d_cut.wav' % (out, bits), 'wb').write(data[: len(data) // 2])
