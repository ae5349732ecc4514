"""JSON text of many numbers at once, for the MCAP recorder's messages.

Plan values are written with 9 decimals (nm, nA) from tables of digits, a few microseconds per row
of 80 values where `repr` takes 40 us; JSON has no NaN or inf, so those are written as null.
"""

from __future__ import annotations

import numpy as np


def null_nonfinite(text: str) -> str:
    """JSON has no NaN or inf: write them as null.

    Safe on the formatted templates only: their keys hold no "nan" or "inf", so only the %.17g of a
    non-finite float does.
    """
    if "nan" in text:
        text = text.replace("nan", "null")
    if "inf" in text:
        text = text.replace("-inf", "null").replace("inf", "null")
    return text


def _words(texts: list[bytes]) -> np.ndarray:
    """Four-byte texts as uint32 words, so that a table look-up moves a whole word."""
    return np.frombuffer(b"".join(texts), dtype=np.uint32)


# A plan value is 16 bytes, four words: sign and integer part, point and 3 decimals, 4 decimals,
# 2 decimals with the comma. Values that are not finite are written as null.
_INTEGER = _words([f"{i:>4}".encode() for i in range(1000)] + [f"-{i}".rjust(4).encode() for i in range(1000)])
_DECIMALS_3 = _words([f".{i:03}".encode() for i in range(1000)])
_DECIMALS_4 = _words([f"{i:04}".encode() for i in range(10000)])
_DECIMALS_2 = _words([f"{i:02}, ".encode() for i in range(100)])
_NULL = _words([b"    ", b"    ", b"  nu", b"ll, "])


def fixed_words(values: np.ndarray) -> np.ndarray | None:
    """The 16-byte texts of `values` (m, k) as (m, 4 k) uint32 words, each value followed by ", ".

    None if a value is 1000 or more in magnitude (beyond the tables).
    """
    finite = np.isfinite(values)
    a = np.where(finite, values, 0.0)
    if a.size and np.abs(a).max() >= 999.9999999995:
        return None
    q = np.rint(np.abs(a) * 1e9).astype(np.int64)
    integer, fraction = np.divmod(q, 1_000_000_000)
    words = np.empty(values.shape + (4,), dtype=np.uint32)
    words[..., 0] = _INTEGER[integer + 1000 * ((a < 0) & (q > 0))]
    words[..., 1] = _DECIMALS_3[fraction // 1_000_000]
    words[..., 2] = _DECIMALS_4[fraction // 100 % 10_000]
    words[..., 3] = _DECIMALS_2[fraction % 100]
    if not finite.all():
        words[~finite] = _NULL
    return words.reshape(values.shape[0], 4 * values.shape[1])


def format_fixed(values: np.ndarray) -> list[bytes]:
    """Each row of `values` as the inside of a JSON array, with 9 decimals, right-aligned in spaces.

    Vectorised with tables of digits: a few microseconds per row of 80 values, where `repr` takes
    40 us. NaN and inf are written as null. Values of 1000 or more in magnitude fall back to `repr`.
    """
    m, k = values.shape
    if k == 0:
        return [b""] * m
    words = fixed_words(values)
    if words is None:
        return [",".join(repr(v) if np.isfinite(v) else "null" for v in row).encode() for row in values.tolist()]
    return [row.tobytes()[:-2] for row in words]  # without the last ", "
