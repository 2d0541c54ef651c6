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
