"""Test support of the kbcrane packages: start nodes as separate processes (:mod:`.processes`)
and the pytest fixtures every package's tests share (:mod:`.fixtures`). Used by tests only."""
