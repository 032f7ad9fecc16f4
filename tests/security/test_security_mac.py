"""The truncated AES-128-CMAC against RFC 4493's test vectors; any changed input bit fails it."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_bench.security.mac import MAC_BYTES, FrameMac, data_to_authenticator

RFC4493_KEY = bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c")
# (message, CMAC) of RFC 4493 section 4, examples 2 and 3
RFC4493 = [
    ("6bc1bee22e409f96e93d7e117393172a", "070a16b46b4d4144f79bdd9dd04a287c"),
    (
        "6bc1bee22e409f96e93d7e117393172aae2d8a571e03ac9c9eb76fac45af8e5130c81c46a35ce411",
        "dfa66747de9ae63030ca32611497c827",
    ),
]


@pytest.mark.parametrize(("message", "cmac"), RFC4493)
def test_the_mac_is_the_leading_bytes_of_rfc4493_cmac(message: str, cmac: str):
    # split the RFC message into data ID (2 bytes) | payload | freshness value (8 bytes)
    msg = bytes.fromhex(message)
    data_id, payload, fv = (
        int.from_bytes(msg[:2], "big"),
        msg[2:-8],
        int.from_bytes(msg[-8:], "big"),
    )
    assert data_to_authenticator(data_id, payload, fv) == msg
    mac = FrameMac(RFC4493_KEY)
    assert mac.generate(data_id, payload, fv) == bytes.fromhex(cmac)[:MAC_BYTES]
    assert mac.verify(data_id, payload, fv, bytes.fromhex(cmac)[:MAC_BYTES])


def test_a_key_is_16_bytes():
    with pytest.raises(ValueError, match="16 bytes"):
        FrameMac(b"short")


@given(
    key=st.binary(min_size=16, max_size=16),
    data_id=st.integers(0, 0x7FF),
    payload=st.binary(min_size=1, max_size=16),
    fv=st.integers(0, 2**64 - 1),
    which=st.sampled_from(["id", "payload", "fv", "mac"]),
    bit=st.integers(0, 127),
)
def test_changing_any_input_bit_fails_the_check(key, data_id, payload, fv, which, bit):
    mac = FrameMac(key)
    tag = mac.generate(data_id, payload, fv)
    assert mac.verify(data_id, payload, fv, tag)
    if which == "id":
        data_id ^= 1 << (bit % 11)
    elif which == "payload":
        flipped = bytearray(payload)
        flipped[bit % len(payload)] ^= 1 << (bit % 8)
        payload = bytes(flipped)
    elif which == "fv":
        fv ^= 1 << (bit % 64)
    else:
        flipped = bytearray(tag)
        flipped[bit % MAC_BYTES] ^= 1 << (bit % 8)
        tag = bytes(flipped)
    # a 32-bit MAC collides with probability 2^-32 per change: treat as impossible here
    assert not mac.verify(data_id, payload, fv, tag)


def test_another_key_gives_another_mac():
    a, b = FrameMac(bytes(16)), FrameMac(bytes(15) + b"\x01")
    assert a.generate(0x80, b"\x00" * 8, 1) != b.generate(0x80, b"\x00" * 8, 1)


def test_the_security_bench_measures_every_operation():
    from hil_bench.bench.security import format_result, run_security_bench

    result = run_security_bench(repeats=1)  # raises if the receiver refused a valid frame
    for name in ("mac_generate", "mac_verify", "hmac_sha256", "ecu_secure", "plant_verify"):
        assert result[f"us_{name}"] > 0 and result[f"us_{name}_min"] <= result[f"us_{name}"]
    assert "per control period" in format_result(result)
