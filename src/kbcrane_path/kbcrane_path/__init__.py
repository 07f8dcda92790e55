"""kbcrane_path."""
