"""Commissioning a crane: ``kbcrane identify`` (experiment design, estimators, plant I/O, report)."""
