"""kbcrane_hw."""
