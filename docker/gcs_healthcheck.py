"""Container healthcheck of the ground station: GET /api/health must answer 200 with JSON.

Used by docker/gcs.Dockerfile and docker-compose.yml (the slim image has no curl). The port is
the one the server listens on inside the container (VOLIRO_GCS_PORT, default 8000); a URL given
as the first argument overrides it. Exit 0 = healthy, 1 = not (the reason on stderr).
Standard library only, so it runs with any Python in the image.
"""

from __future__ import annotations

import json
import os
import sys
import urllib.error
import urllib.request

HEALTH_PATH = "/api/health"
TIMEOUT_S = 4.0


def health_url() -> str:
    if len(sys.argv) > 1:
        return sys.argv[1]
    port = os.environ.get("VOLIRO_GCS_PORT", "8000")
    return f"http://127.0.0.1:{port}{HEALTH_PATH}"


def main() -> int:
    url = health_url()
    try:
        with urllib.request.urlopen(url, timeout=TIMEOUT_S) as response:
            body = json.loads(response.read().decode("utf-8"))
    except (urllib.error.URLError, OSError, ValueError) as exc:
        print(f"unhealthy: {url}: {exc}", file=sys.stderr)
        return 1
    if not isinstance(body, dict) or "status" not in body:
        print(f"unhealthy: {url} answered without a status field: {body!r}", file=sys.stderr)
        return 1
    print(f"healthy: {url}: status={body['status']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
