"""kbcrane_control."""
