"""Headless Chromium on the web dashboard, as the benches and the browser tests drive it
(Playwright with Debian's ``/usr/bin/chromium``: it cannot download its own here)."""

CHROMIUM = "/usr/bin/chromium"
#: as root on these machines; without the background-networking flags Chromium keeps
#: trying to reach the (closed) network
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
#: a Bokeh model of the page by name, in the page's JavaScript (null before the document is there)
MODEL = "name => window.Bokeh && Bokeh.documents.length ? Bokeh.documents[0].get_model_by_name(name) : null"


def launch(playwright):
    """A headless Chromium browser (``playwright``: an open ``sync_playwright()``)."""
    return playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
