"""API keys with scopes: 401 without/unknown key, 403 without the scope, open mode warns."""

from __future__ import annotations

from tests.service.helpers import record_body

KEYS = "reader-key-1:read,writer-key-1:write,admin-key-01:admin"
CABLE = {"name": "SH7-C12", "preset": "papaloapan-sh7-c12"}


def test_reads_and_writes_need_keys(make_client):
    c = make_client(api_keys=KEYS)
    assert c.get("/api/v1/health").status_code == 200  # liveness stays open
    r = c.get("/api/v1/cables")
    assert r.status_code == 401 and "API key is required" in r.json()["detail"]
    assert r.headers["www-authenticate"] == "Bearer"
    assert c.get("/api/v1/cables", headers={"X-API-Key": "wrong-key-123"}).status_code == 401
    assert c.get("/api/v1/cables", headers={"X-API-Key": "reader-key-1"}).status_code == 200
    r = c.post("/api/v1/cables", json=CABLE, headers={"X-API-Key": "reader-key-1"})
    assert r.status_code == 403 and "'write' is needed" in r.json()["detail"]
    assert c.post("/api/v1/cables", json=CABLE).status_code == 401
    r = c.post("/api/v1/cables", json=CABLE, headers={"Authorization": "Bearer writer-key-1"})
    assert r.status_code == 201
    r = c.post(
        "/api/v1/cables/SH7-C12/records",
        json=record_body(0),
        headers={"X-API-Key": "reader-key-1"},
    )
    assert r.status_code == 403
    r = c.post(
        "/api/v1/cables/SH7-C12/records", json=record_body(0), headers={"X-API-Key": "admin-key-01"}
    )
    assert r.status_code == 201
    lst = c.get("/api/v1/cables/SH7-C12/records", headers={"X-API-Key": "reader-key-1"}).json()
    assert lst["total"] == 1


def test_admin_scope(make_client):
    c = make_client(api_keys=KEYS)
    path = "/api/v1/ingest/files"
    assert c.get(path, headers={"X-API-Key": "writer-key-1"}).status_code == 403
    assert c.get(path, headers={"X-API-Key": "admin-key-01"}).status_code == 200


def test_public_read(make_client):
    c = make_client(api_keys=KEYS, public_read=True)
    assert c.get("/api/v1/cables").status_code == 200
    assert c.post("/api/v1/cables", json=CABLE).status_code == 401


def test_open_mode_says_so_loudly(make_client, capsys):
    c = make_client()
    assert c.get("/api/v1/health").json()["open_access"] is True
    assert "runs OPEN" in capsys.readouterr().err
    assert c.post("/api/v1/cables", json=CABLE).status_code == 201


def test_keys_are_compared_in_constant_time(monkeypatch):
    """Every configured key goes through hmac.compare_digest (no early-exit dict lookup)."""
    import hmac

    from service.api import deps

    calls = []
    real = hmac.compare_digest

    def spy(a, b):
        calls.append((a, b))
        return real(a, b)

    monkeypatch.setattr(deps.hmac, "compare_digest", spy)
    keys = {"reader-key-1": "read", "writer-key-1": "write", "admin-key-01": "admin"}
    assert deps.scope_of_key(keys, "writer-key-1") == "write"
    assert len(calls) == 3  # all keys, not only up to the match
    assert deps.scope_of_key(keys, "wrong-key-123") is None
    assert deps.scope_of_key(keys, "clé-non-ascii-é") is None  # no TypeError from str digests


def test_non_ascii_key_header_is_401(make_client):
    c = make_client(api_keys=KEYS)
    r = c.get("/api/v1/cables", headers={"X-API-Key": "r\u00e9ader-key-1".encode("latin-1")})
    assert r.status_code == 401, r.text


WRITE_PATHS = [
    ("post", "/api/v1/cables"),
    ("post", "/api/v1/cables/SH7-C12/records"),
    ("post", "/api/v1/ingest/mcap"),
    ("post", "/api/v1/cables/SH7-C12/identification"),
    ("post", "/api/v1/cables/SH7-C12/calibration"),
    ("post", "/api/v1/cables/SH7-C12/simulations"),
    ("post", "/api/v1/cables/SH7-C12/damper-studies"),
    ("post", "/api/v1/cables/SH7-C12/diagnosis"),
]


def test_every_write_route_needs_the_write_scope(make_client):
    """Including the other areas' routers: a read key gets 403, no key 401, for each."""
    c = make_client(api_keys=KEYS)
    spec = c.get("/api/v1/openapi.json", headers={"X-API-Key": "reader-key-1"}).json()
    routes = {
        (m, "/api/v1" + p if not p.startswith("/api/v1") else p)
        for p, item in spec["paths"].items()
        for m in item
        if m not in ("get", "head", "options", "parameters")
    }
    listed = {(m, p.replace("SH7-C12", "{name}")) for m, p in WRITE_PATHS}
    assert listed <= routes, listed - routes
    for method, path in sorted(routes):
        url = path.replace("{name}", "SH7-C12")
        url = url.replace("{", "").replace("}", "")  # any other path parameter: a name
        r = c.request(method, url, json={}, headers={"X-API-Key": "reader-key-1"})
        assert r.status_code == 403, (method, path, r.status_code, r.text)
        assert c.request(method, url, json={}).status_code == 401, (method, path)
