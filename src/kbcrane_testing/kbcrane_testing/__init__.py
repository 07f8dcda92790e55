"""Test support of the kbcrane packages: processes, fixtures, end-to-end checks."""
