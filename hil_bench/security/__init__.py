"""Security of the bench's control path and links (issue 13, docs/security.md).

- :mod:`~hil_bench.security.mac`: the SecOC-style truncated MAC (AES-128-CMAC) of a frame;
- :mod:`~hil_bench.security.freshness`: freshness values (sender counter, receiver window);
- :mod:`~hil_bench.security.secured_pdu`: the cryptographic PDU that carries them next to the
  authentic frame, and the sender/receiver that pair, check and count;
- :mod:`~hil_bench.security.keys`: the rig key (``hil-bench keygen``, ``--key-file``,
  ``HIL_BENCH_KEY_FILE``, an ephemeral key per ``run``/``soak``);
- :mod:`~hil_bench.security.certs` and :mod:`~hil_bench.security.zenoh_acl`: certificates and
  the Zenoh TLS / access-control configurations (``hil-bench certs``).

Pure cores (no I/O, no clock) except ``keys`` and ``certs``, which write files.
"""
