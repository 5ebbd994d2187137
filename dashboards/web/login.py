"""The web dashboard's login: a token checked on the server side, for the page and its
WebSocket alike.

``rig dashboard`` bound to 127.0.0.1 (its default, ``LOCAL_HOSTS``) needs none; bound to
any other address it refuses to start without a token (``--token-file FILE``, else the
environment's ``RIG_DASHBOARD_TOKEN``), and every request must carry the signed cookie
that ``/login`` sets once the token is given. ``token_auth`` is a Bokeh ``AuthProvider``:
Bokeh's page handler and its WebSocket handler are both ``tornado.web.authenticated``,
so neither the page nor a session's WebSocket is served without it (the page redirects
to ``/login``; a WebSocket is refused with 403 before its handshake). The cookie is signed
with a secret drawn at the server's start (a restart logs everyone out).
"""

from __future__ import annotations

import hmac
import html
import os
import secrets
from pathlib import Path

LOCAL_HOSTS = ("127.0.0.1", "localhost")  #: addresses served without a login
TOKEN_VARIABLE = "RIG_DASHBOARD_TOKEN"
COOKIE = "rig_dashboard"
LOGIN_URL = "/login"

_FORM = """<!doctype html><title>afc-rig dashboard: login</title>
<h2>afc-rig dashboard</h2><p>{message}</p>
<form method="post" action="/login"><input type="hidden" name="next" value="{next}">
<label>token <input type="password" name="token" id="token" autofocus></label>
<button type="submit" id="login">log in</button></form>"""


class LoginError(ValueError):
    """Why the dashboard will not start (one line)."""


def resolve_token(host: str, token_file: str | None) -> str | None:
    """The token the dashboard requires (None: no login, on 127.0.0.1 without one);
    ``LoginError`` if it is bound elsewhere without one, or the file is unreadable or empty."""
    if token_file:
        try:
            token = Path(token_file).read_text(encoding="utf-8").strip()
        except (OSError, UnicodeDecodeError) as exc:
            raise LoginError(f"--token-file {token_file}: {type(exc).__name__}: {exc}") from None
        if not token:
            raise LoginError(f"--token-file {token_file}: the file is empty")
        return token
    token = os.environ.get(TOKEN_VARIABLE, "").strip()
    if token:
        return token
    if host not in LOCAL_HOSTS:
        raise LoginError(
            f"--host {host}: bound beyond 127.0.0.1 the dashboard requires a login: give --token-file FILE "
            f"or set {TOKEN_VARIABLE}"
        )
    return None


def token_auth(token: str):
    """Bokeh's auth hooks for ``token`` (an ``AuthProvider``): the user is the signed
    cookie's, set by ``/login`` when the token given matches (compared in constant time);
    its ``cookie_secret`` signs the cookie (the server's ``cookie_secret``)."""
    from bokeh.server.auth_provider import AuthProvider
    from tornado.web import HTTPError, RequestHandler

    secret, want = secrets.token_hex(32), token.encode()

    class Login(RequestHandler):
        def get(self) -> None:
            self.write(_FORM.format(message="give the dashboard's token", next=html.escape(self._next())))

        def post(self) -> None:
            given = self.get_body_argument("token", "").encode()
            if not hmac.compare_digest(given, want):
                self.set_status(403)
                self.write(_FORM.format(message="<b>wrong token</b>", next=html.escape(self._next())))
                return
            self.set_secure_cookie(COOKIE, "operator", httponly=True, samesite="Strict")
            self.redirect(self._next())

        def _next(self) -> str:
            nxt = self.get_argument("next", "/")
            return nxt if nxt.startswith("/") and not nxt.startswith("//") else "/"

    async def user(handler) -> str | None:
        """The cookie's user; a WebSocket without it is refused (403) before its
        handshake (Bokeh's check, after it, could only drop the connection)."""
        value = handler.get_secure_cookie(COOKIE)
        if not value and handler.request.headers.get("Upgrade", "").lower() == "websocket":
            raise HTTPError(403)
        return value.decode() if value else None

    class TokenAuth(AuthProvider):
        cookie_secret = secret

        @property
        def get_user_async(self):
            return user

        @property
        def login_url(self) -> str:
            return LOGIN_URL

        @property
        def login_handler(self):
            return Login

    return TokenAuth()
