"""CAN bus load of a set of periodic frames: frame lengths in bits including bit stuffing.

Classic CAN 2.0 data frame, standard 11-bit ID: SOF 1 + ID 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 +
data 8n + CRC 15 + CRC delimiter 1 + ACK 2 + EOF 7 + intermission 3 = 47 + 8n bits. Extended
29-bit ID: 67 + 8n. Stuffing (a complementary bit after five equal ones) applies from SOF to the
end of the CRC, 34 + 8n bits (54 + 8n extended); the worst case adds floor((m - 1) / 4) bits
over those m bits (the standard bound, e.g. Davis et al. 2007, "CAN schedulability analysis").
"""

from __future__ import annotations

from collections.abc import Iterable


def frame_bits(dlc: int, extended: bool = False, stuffing: str = "worst") -> int:
    """Bits on the wire for one data frame of ``dlc`` bytes, intermission included.

    :param stuffing: ``"worst"`` (bound), ``"none"`` (nominal, no stuff bits).
    """
    if not 0 <= dlc <= 8:
        raise ValueError(f"classic CAN DLC must be 0..8, got {dlc}")
    fixed = 67 if extended else 47
    stuffed_region = (54 if extended else 34) + 8 * dlc
    extra = (stuffed_region - 1) // 4 if stuffing == "worst" else 0
    return fixed + 8 * dlc + extra


def bus_load(frames: Iterable[tuple[int, float, bool]], bitrate: float = 500_000.0, stuffing: str = "worst") -> float:
    """Fraction of the bus used by ``(dlc, rate_hz, extended)`` frames at ``bitrate`` bit/s."""
    return sum(frame_bits(dlc, ext, stuffing) * rate for dlc, rate, ext in frames) / bitrate
