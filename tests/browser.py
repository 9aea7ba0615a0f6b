"""Debian's Chromium for the browser tests, launched so that it reaches nothing off this machine.

Without these switches a headless Chromium looks up and contacts Google's services on start
(accounts.google.com, update.googleapis.com, DNS through the system resolver; seen with strace).
``--host-resolver-rules`` answers every host name but loopback with "not found" inside the
browser, so no lookup leaves it; the other switches stop the background services that would ask.
What remains is the network stack's IPv6 reachability probe, a UDP ``connect()`` to
2001:4860:4860::8888 that sends no datagram (no command-line switch turns it off).
"""

from __future__ import annotations

from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1, EXCLUDE localhost",
    "--disable-extensions", "--disable-default-apps", "--no-pings",
    "--disable-domain-reliability", "--disable-client-side-phishing-detection",
    "--disable-features=DnsOverHttps,OptimizationHints,MediaRouter,DialMediaRouteProvider",
]


def have_chromium() -> bool:
    return Path(CHROMIUM).exists()


def launch(playwright, **kwargs):
    """A headless Chromium browser from a ``sync_playwright()`` context."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS,
                                      headless=True, **kwargs)
