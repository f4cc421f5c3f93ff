#!/usr/bin/env python3
"""The security checks of a live `drivelab serve`, as an attacker's page or a DNS-rebinding
site would try them (Python's standard library only: raw HTTP over a socket).

    python3 tests/security/check_server.py http://127.0.0.1:PORT WORKSPACE

Checks: cross-site POSTs (text/plain, foreign Origin) refused; a foreign Host refused (the
catalog file not served to it); a WebSocket upgrade from a foreign Origin refused; names and
paths that would leave the workspace refused; an oversize run refused; at most four UI runs at
a time; deleting a run whose folder holds other files deletes only the run's. Exit 1 on any
failure.
"""
import json
import os
import socket
import sys
import time
from urllib.parse import urlparse

BASE = urlparse(sys.argv[1])
WS = sys.argv[2]
HOST, PORT = BASE.hostname, BASE.port
failures = 0


def request(method, path, body=b"", headers=None):
    h = {"Host": f"{HOST}:{PORT}", "Connection": "close"}
    h.update(headers or {})
    if body:
        h["Content-Length"] = str(len(body))
    head = f"{method} {path} HTTP/1.1\r\n" + "".join(f"{k}: {v}\r\n" for k, v in h.items()) + "\r\n"
    with socket.create_connection((HOST, PORT), timeout=30) as s:
        s.sendall(head.encode() + body)
        data = b""
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
            head_end = data.find(b"\r\n\r\n")
            if head_end >= 0:
                length = [l.split(b":", 1)[1] for l in data[:head_end].lower().split(b"\r\n")
                          if l.startswith(b"content-length:")]
                if length and len(data) >= head_end + 4 + int(length[0]):
                    break
    status = int(data[9:12])
    return status, data.split(b"\r\n\r\n", 1)[-1]


def expect(what, got, want):
    global failures
    ok = got in want if isinstance(want, (set, tuple)) else got == want
    print(("ok   " if ok else "FAIL ") + f"{what}: {got}" + ("" if ok else f" (expected {want})"))
    failures += 0 if ok else 1


JSON = {"Content-Type": "application/json"}
run_body = json.dumps({"vehicle": "city-bus", "cycle": "ny_bus", "speed": "max"}).encode()

# Cross-site requests: a form or fetch from another site cannot send JSON without a
# preflight; it sends text/plain, and its Origin.
expect("POST /api/runs as text/plain", request("POST", "/api/runs", run_body, {"Content-Type": "text/plain"})[0], 415)
expect("POST /api/vehicles as text/plain",
       request("POST", "/api/vehicles", b'{"name":"x","base":"city-bus"}', {"Content-Type": "text/plain"})[0], 415)
expect("POST /api/runs from Origin evil.example",
       request("POST", "/api/runs", run_body, {**JSON, "Origin": "https://evil.example"})[0], 403)
expect("DELETE from Origin evil.example", request("DELETE", "/api/runs/1", b"", {"Origin": "https://evil.example"})[0], 403)

# DNS rebinding: the attacker's name in Host.
expect("GET /api/files/catalog.sqlite with Host attacker.example",
       request("GET", "/api/files/catalog.sqlite", headers={"Host": "attacker.example"})[0], 421)
expect("GET / with Host attacker.example", request("GET", "/", headers={"Host": "attacker.example:80"})[0], 421)

# WebSocket upgrade from a foreign page.
ws_headers = {"Upgrade": "websocket", "Sec-WebSocket-Version": "13",
              "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==", "Origin": "https://evil.example"}
expect("WebSocket from Origin evil.example", request("GET", "/api/runs/1/live", headers=ws_headers)[0], 403)

# Traversal.
expect("a vehicle saved as ../escape",
       request("POST", "/api/vehicles", b'{"name":"../escape","base":"city-bus"}', JSON)[0], 400)
expect("GET /api/files/../../etc/passwd", request("GET", "/api/files/..%2F..%2Fetc%2Fpasswd")[0], (400, 404))
expect("GET /api/vehicles/..%2F..%2Fetc%2Fpasswd", request("GET", "/api/vehicles/..%2F..%2Fetc%2Fpasswd")[0], (400, 404))

# Oversize: an hour at 1 kHz of every signal.
big = json.dumps({"vehicle": "city-bus", "scenario": "cruise",
                  "settings": {"duration_s": 3600, "record_hz": 1000}}).encode()
expect("a run of 3600 s at 1000 Hz", request("POST", "/api/runs", big, JSON)[0], 422)

# Concurrency: runs at real time last; the fifth at once is refused.
slow = json.dumps({"vehicle": "city-bus", "cycle": "manhattan_bus", "speed": "x1"}).encode()
codes = [request("POST", "/api/runs", slow, JSON) for _ in range(5)]
expect("four UI runs accepted", [c for c, _ in codes[:4]], [202] * 4)
expect("the fifth at once refused", codes[4][0], 429)
for c, body in codes:
    if c == 202:
        rid = json.loads(body)["id"]
        request("POST", f"/api/runs/{rid}/cancel")
deadline = time.time() + 30
while time.time() < deadline:
    runs = json.loads(request("GET", "/api/runs")[1])
    if not any(r["status"] == "running" for r in runs):
        break
    time.sleep(0.2)

# Delete safety: a run written into the vehicles folder (`drivelab run --out ws/vehicles`,
# done by the caller before this script) takes only its own files away.
runs = json.loads(request("GET", "/api/runs")[1])
into_vehicles = [r for r in runs if os.path.realpath(r.get("dir", "")) == os.path.realpath(os.path.join(WS, "vehicles"))]
if into_vehicles:
    status, _ = request("DELETE", f"/api/runs/{into_vehicles[0]['id']}")
    expect("DELETE of the run written into vehicles/", status, 204)
    expect("the saved vehicle is still there", os.path.isfile(os.path.join(WS, "vehicles", "kept.toml")), True)
else:
    expect("a run written into vehicles/ to delete", False, True)

# The server's own requests still work.
expect("GET /api/runs", request("GET", "/api/runs")[0], 200)
print(f"{failures} failure(s)")
sys.exit(1 if failures else 0)
