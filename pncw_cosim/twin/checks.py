"""The twin's options checked before anything connects: the duration, the alarm's settings,
node ids, the security files; each refusal one line (TwinInputError) naming the option."""

from __future__ import annotations

import math
from pathlib import Path

from ..files import FileRefused, cut, read_regular_file
from .errors import TwinInputError

#: the longest run [s]: a twin records every output at every base step in memory (about
#: half a gigabyte an hour for the drilling cycle's rig), so a shift is several runs
MAX_DURATION = 4 * 3600.0
#: the largest certificate or key file read [bytes]
KEY_FILE_LIMIT = 1 << 20


def _shown(value) -> str:
    return cut(str(value), 40)


def check_duration(duration: float) -> float:
    """duration [s], finite, positive and at most MAX_DURATION."""
    try:
        value = float(duration)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= MAX_DURATION):
        raise TwinInputError(
            f"--duration {_shown(duration)}: expected a positive number of seconds, at most "
            f"{MAX_DURATION:g} (the run is recorded in memory; follow a longer shift in runs)"
        )
    return value


def check_alarm(threshold: float, hold: float, tau: float) -> None:
    """The alarm's settings: finite, threshold > 0, hold >= 0, tau >= 0."""
    for option, value, positive in (
        ("--threshold", threshold, True),
        ("--hold", hold, False),
        ("--tau", tau, False),
    ):
        try:
            number = float(value)
        except (TypeError, ValueError):
            number = math.nan
        if not math.isfinite(number) or number < 0 or (positive and number == 0):
            expected = "a positive" if positive else "a non-negative"
            unit = "Pa" if option == "--threshold" else "s"
            raise TwinInputError(f"{option} {_shown(value)}: expected {expected} number [{unit}]")


def check_node_id(option: str, text: str):
    """The ua.NodeId of text, its namespace 0..65535 and a numeric identifier 0..2**32-1."""
    from asyncua import ua

    expected = "expected e.g. ns=2;s=Z.Position (ns 0..65535, i 0..4294967295)"
    try:
        node_id = ua.NodeId.from_string(text)
    except Exception:
        raise TwinInputError(f"{option} {cut(text, 120)}: not a node id; {expected}") from None
    numeric = isinstance(node_id.Identifier, int)
    if not 0 <= node_id.NamespaceIndex <= 0xFFFF or (
        numeric and not 0 <= node_id.Identifier <= 0xFFFFFFFF
    ):
        raise TwinInputError(f"{option} {cut(text, 120)}: out of range; {expected}")
    return node_id


def _read(option: str, path: str) -> bytes:
    try:
        return read_regular_file(Path(path), KEY_FILE_LIMIT)
    except FileRefused as exc:
        raise TwinInputError(f"{option} {cut(path, 120)}: {exc.problem}") from None


def check_security_files(certificate, private_key, server_certificate) -> None:
    """The certificate files read and parsed (PEM or DER), the private key the one of the
    client's certificate; never a word of their contents in a message."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    def certificate_of(option: str, path: str):
        data = _read(option, path)
        for load in (x509.load_pem_x509_certificate, x509.load_der_x509_certificate):
            try:
                return load(data)
            except Exception:
                continue
        raise TwinInputError(
            f"{option} {cut(path, 120)}: not a readable certificate; expected X.509, PEM or DER"
        )

    def key_of(option: str, path: str):
        data = _read(option, path)
        for load in (serialization.load_pem_private_key, serialization.load_der_private_key):
            try:
                return load(data, None)
            except Exception:
                continue
        raise TwinInputError(
            f"{option} {cut(path, 120)}: not a readable private key; expected an "
            "unencrypted PEM or DER key"
        )

    ours = certificate_of("--certificate", certificate) if certificate else None
    key = key_of("--private-key", private_key) if private_key else None
    if server_certificate:
        certificate_of("--server-certificate", server_certificate)
    if ours is not None and key is not None:
        try:
            same = ours.public_key().public_numbers() == key.public_key().public_numbers()
        except Exception:
            same = False
        if not same:
            raise TwinInputError(
                f"--private-key {cut(private_key, 120)}: not the key of --certificate "
                f"{cut(certificate, 120)}; expected the matching pair"
            )
