"""Fixed-decimal text of a float table, as Python's ``"%.<d>f"`` writes it, in NumPy.

Python formats each float correctly rounded (the exact binary value, ties to even); at 9
columns and 12 decimals that was 1.4 s of a 1E6-point run's CSV. Here the digits come from
integer arithmetic on whole columns: a value splits exactly into its integer part and its
fraction (both floats, |v| < 2^52), the fraction times 10^d is rounded to an integer, and only
where that product lies within 1e-3 of a half (its rounding error is below 1.2e-4) is the
value rounded exactly, with Python's integers. The bytes are laid out in fixed-width fields
and the padding squeezed out. Tables this cannot take (NaN, inf, |v| >= 1e15, more than 12
decimals) go through Python's formatting. tests/test_io.py compares both on every case.
"""
from __future__ import annotations

import functools
from fractions import Fraction

import numpy as np

INTEGER_DIGITS = 15      # the integer part's field (|v| < 1e15)
MAX_DECIMALS = 12        # 10^d 2^-53 <= 1.2e-4: the scaled fraction's rounding error
NEAR_HALF = 1e-3         # a scaled fraction this close to .5 is rounded exactly
PAD = 0                  # the padding byte, squeezed out


def format_fixed(table: np.ndarray, decimals: int) -> str:
    """The rows of ``table`` (n, m) as text: ``decimals`` decimals, comma-separated, one
    line each; equal to ``("%.{d}f," * m) % row`` with the last comma a newline."""
    table = np.ascontiguousarray(table, dtype=np.float64)
    if not _fits(table, decimals):
        row = ",".join([f"%.{decimals}f"] * table.shape[1]) + "\n"
        return (row * table.shape[0]) % tuple(table.ravel().tolist())
    m = table.shape[1]
    values = table.ravel()
    negative = np.signbit(values)
    whole, fraction = np.divmod(np.abs(values), 1.0)
    scale = 10 ** decimals
    scaled = fraction * scale
    digits = np.rint(scaled).astype(np.int64)
    near = np.abs(scaled - np.floor(scaled) - 0.5) < NEAR_HALF
    for i in np.flatnonzero(near):  # ties and near-ties: the exact value, ties to even
        digits[i] = round(Fraction(float(abs(values[i]))) * scale) - int(whole[i]) * scale
    carry = digits >= scale
    digits[carry] -= scale
    whole = whole.astype(np.int64) + carry
    width = 1 + INTEGER_DIGITS + 1 + decimals + 1
    field = np.full((values.size, width), PAD, dtype=np.uint8)
    # the integer part right-aligned before the point, its sign just before its first digit
    length = np.asarray(np.searchsorted(10 ** np.arange(1, INTEGER_DIGITS, dtype=np.int64),
                                        whole, side="right")) + 1
    longest = int(length.max())  # the columns left of it stay padding
    field[:, 1 + INTEGER_DIGITS - longest:INTEGER_DIGITS + 1] = _digits(whole, longest)
    for short in range(1, longest):  # the leading zeros of the shorter ones
        rows = np.flatnonzero(length == short)
        field[rows, 1 + INTEGER_DIGITS - longest:1 + INTEGER_DIGITS - short] = PAD
    field[negative, INTEGER_DIGITS - length[negative]] = ord("-")
    field[:, INTEGER_DIGITS + 1] = ord(".")
    field[:, INTEGER_DIGITS + 2:-1] = _digits(digits, decimals)
    field[:, -1] = ord(",")
    field[m - 1::m, -1] = ord("\n")
    return field[field != PAD].tobytes().decode("ascii")


@functools.cache
def _six_digits() -> np.ndarray:
    """(10^6,) uint64: the six ASCII digits of every number below a million, packed in the
    low six bytes in text order (a gather of one word a number, not of six bytes)."""
    numbers = np.arange(10 ** 6, dtype=np.int64)
    text = np.zeros((10 ** 6, 8), dtype=np.uint8)
    text[:, :6] = 48 + numbers[:, None] // 10 ** np.arange(5, -1, -1) % 10
    return text.view("<u8").ravel()


def _digits(numbers: np.ndarray, count: int) -> np.ndarray:
    """(n, count) ASCII digits of non-negative integers below 10^count, leading zeros kept:
    six at a time from a table (integer division is NumPy's slowest step)."""
    table = _six_digits()
    groups = -(-count // 6)
    out = np.empty((numbers.size, groups, 8), dtype=np.uint8)
    rest = numbers
    for g in range(groups - 1, -1, -1):
        rest, low = np.divmod(rest, 10 ** 6)
        out[:, g, :].view("<u8")[:, 0] = table[low]
    return out[:, :, :6].reshape(numbers.size, groups * 6)[:, groups * 6 - count:]


def _fits(table: np.ndarray, decimals: int) -> bool:
    return (table.ndim == 2 and table.size > 0 and 0 < decimals <= MAX_DECIMALS
            and bool(np.isfinite(table).all())
            and float(np.abs(table).max()) < 10.0 ** INTEGER_DIGITS)


def as_written(values: np.ndarray, decimals: int) -> np.ndarray:
    """``values`` as their ``"%.<d>f"`` text reads back: what a controller takes from the
    program (the times and speeds written beside them follow from these), with a value that
    rounds to zero from below read as 0, not -0."""
    values = np.asarray(values, dtype=np.float64).ravel()
    if values.size == 0:
        return values.copy()
    text = format_fixed(values[:, None], decimals)
    return np.array(text.split(), dtype=np.float64) + 0.0
