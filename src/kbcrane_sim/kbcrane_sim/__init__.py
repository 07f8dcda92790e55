"""kbcrane_sim."""
