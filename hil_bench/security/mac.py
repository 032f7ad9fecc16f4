"""The truncated message authentication code of a secured frame, as AUTOSAR SecOC builds it.

DataToAuthenticator = Data ID (16 bit) ‖ authentic PDU ‖ complete freshness value (64 bit),
all big endian (AUTOSAR SWS SecOC, "Authentication of the Secured I-PDU": SWS_SecOC_00031);
the authenticator is AES-128-CMAC (NIST SP 800-38B, RFC 4493) of it, truncated to its most
significant ``MAC_BITS`` bits (SWS_SecOC_00036). The data ID is the authentic frame's CAN ID,
so a valid MAC of one frame type is not one of another.

Why CMAC and not HMAC-SHA256: CMAC/AES-128 is what the SecOC profiles specify (profile 1
"24Bit-CMAC-8Bit-FV", profile 3 "JASPAR"), so an ECU with a hardware security module can check
our frames with the primitive it has; and here it is the cheaper of the two (``hil-bench bench
security``): the key schedule is computed once and each MAC starts from a copy of that state.
The primitive is the ``cryptography`` package's, never hand-written. 32 bits of MAC, as in the
Profile 3 family's longer variants: a forger's chance per frame is 2^-32, and the receiver
counts every failure, so a brute-force attempt is loud long before it is likely to succeed.
"""

from __future__ import annotations

import hmac

from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

KEY_BYTES = 16  #: AES-128
MAC_BITS = 32  #: truncated MAC carried in the frame
MAC_BYTES = MAC_BITS // 8
FRESHNESS_BYTES = 8  #: complete freshness value in the DataToAuthenticator


def data_to_authenticator(data_id: int, payload: bytes, freshness: int) -> bytes:
    """Data ID ‖ payload ‖ complete freshness value (SWS_SecOC_00031), big endian."""
    return data_id.to_bytes(2, "big") + payload + freshness.to_bytes(FRESHNESS_BYTES, "big")


class FrameMac:
    """Truncated AES-128-CMAC of frames under one key.

    ``generate(data_id, payload, freshness)`` gives ``MAC_BYTES`` bytes; ``verify`` compares in
    constant time (:func:`hmac.compare_digest`).
    """

    __slots__ = ("_base",)

    def __init__(self, key: bytes) -> None:
        if len(key) != KEY_BYTES:
            raise ValueError(f"a SecOC key is {KEY_BYTES} bytes (AES-128), got {len(key)}")
        self._base = CMAC(algorithms.AES128(key))  # the key schedule, once

    def generate(self, data_id: int, payload: bytes, freshness: int) -> bytes:
        """The truncated MAC: the most significant MAC_BITS of the CMAC (SWS_SecOC_00036)."""
        cmac = self._base.copy()
        cmac.update(data_to_authenticator(data_id, payload, freshness))
        return cmac.finalize()[:MAC_BYTES]

    def verify(self, data_id: int, payload: bytes, freshness: int, mac: bytes) -> bool:
        """Whether ``mac`` is the truncated MAC of the frame with this freshness value."""
        return hmac.compare_digest(self.generate(data_id, payload, freshness), mac)
