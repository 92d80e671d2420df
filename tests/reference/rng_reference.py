#!/usr/bin/env python3
"""Independent reference for src/rng.rs: ChaCha20 (RFC 8439 block function, 64-bit counter and
64-bit stream id as in rand_chacha), Lemire's bounded integers and a partial Fisher-Yates
shuffle. Prints the golden values that src/rng.rs pins. Standard library only."""
import struct

MASK = 0xFFFFFFFF

def rotl(v, c):
    return ((v << c) & MASK) | (v >> (32 - c))

def quarter(s, a, b, c, d):
    s[a] = (s[a] + s[b]) & MASK; s[d] = rotl(s[d] ^ s[a], 16)
    s[c] = (s[c] + s[d]) & MASK; s[b] = rotl(s[b] ^ s[c], 12)
    s[a] = (s[a] + s[b]) & MASK; s[d] = rotl(s[d] ^ s[a], 8)
    s[c] = (s[c] + s[d]) & MASK; s[b] = rotl(s[b] ^ s[c], 7)

def block(key_words, counter, stream):
    state = [0x61707865, 0x3320646E, 0x79622D32, 0x6B206574] + key_words + [
        counter & MASK, counter >> 32, stream & MASK, stream >> 32]
    s = list(state)
    for _ in range(10):
        quarter(s, 0, 4, 8, 12); quarter(s, 1, 5, 9, 13); quarter(s, 2, 6, 10, 14); quarter(s, 3, 7, 11, 15)
        quarter(s, 0, 5, 10, 15); quarter(s, 1, 6, 11, 12); quarter(s, 2, 7, 8, 13); quarter(s, 3, 4, 9, 14)
    return [(x + y) & MASK for x, y in zip(s, state)]

class Rng:
    def __init__(self, seed, stream=0):
        key = struct.pack("<Q", seed) + bytes(24)
        self.key = list(struct.unpack("<8I", key))
        self.stream, self.counter, self.words = stream, 0, []

    def next_u32(self):
        if not self.words:
            self.words = block(self.key, self.counter, self.stream)
            self.counter += 1
        return self.words.pop(0)

    def next_u64(self):
        lo = self.next_u32()
        return lo | (self.next_u32() << 32)

    def below(self, n):
        m = self.next_u64() * n
        low = m & 0xFFFFFFFFFFFFFFFF
        if low < n:
            threshold = (2**64 - n) % n
            while low < threshold:
                m = self.next_u64() * n
                low = m & 0xFFFFFFFFFFFFFFFF
        return m >> 64

    def sample_indices(self, n, k):
        pool = list(range(n))
        for i in range(k):
            j = i + self.below(n - i)
            pool[i], pool[j] = pool[j], pool[i]
        return pool[:k]

if __name__ == "__main__":
    print("zero key:", struct.pack("<Q", Rng(0).next_u64()).hex())
    r = Rng(7); print("seed 7 next_u64:", [r.next_u64() for _ in range(3)])
    r = Rng(7); print("seed 7 below(10):", [r.below(10) for _ in range(8)])
    r = Rng(42); print("seed 42 sample_indices(130, 5):", r.sample_indices(130, 5))
    r = Rng(5, 1); print("seed 5 stream 1 next_u64:", r.next_u64())
    ids = list(range(100)); r = Rng(7)
    print("sample 20 of range(0,100) seed 7:", sorted(ids[i] for i in r.sample_indices(100, 20)))
