"""Test support of the live view (tests and the benchmark only): a free port, ``kbcrane view`` as a
process, and Debian's headless chromium through selenium (never a browser download)."""

from __future__ import annotations

import os
import shutil
import socket
import time
from pathlib import Path
from typing import Any

#: Debian's packages (scripts/setup.sh installs them when missing).
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
#: What chromium needs as root in a container, and what keeps it off the network.
CHROMIUM_ARGS = (
    "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--no-first-run",
    "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage", "--window-size=1400,1000",
)


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def browser_available() -> str | None:
    """None when chromium and chromedriver are installed, else what is missing."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.access(p, os.X_OK)]
    return ", ".join(missing) + " missing (scripts/setup.sh installs Debian's chromium chromium-driver)" if missing else None


def headless_chromium(user_data_dir: Path) -> Any:
    """A selenium WebDriver on Debian's chromium, headless, with a fresh profile in ``user_data_dir``."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in CHROMIUM_ARGS:
        opts.add_argument(arg)
    opts.add_argument(f"--user-data-dir={user_data_dir}")
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def view_cmd(ns: str, port: int, http_port: int, *extra: str) -> list[str]:
    """``kbcrane --ns NS view ...`` with this interpreter's console script."""
    import sys

    exe = Path(sys.executable).parent / "kbcrane"
    return [str(exe) if exe.exists() else (shutil.which("kbcrane") or "kbcrane"), "--ns", ns, "view",
            "--port", str(port), "--http-port", str(http_port), *extra]


def wait_listening(port: int, timeout: float = 30.0) -> bool:
    """True once something accepts TCP connections on 127.0.0.1:``port``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.1)
    return False
