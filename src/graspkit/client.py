"""A Python client of ``graspkit serve`` with timeouts and retries (httpx).

>>> c = Client("http://127.0.0.1:8000", token="...")
>>> c.grasp("rgb.png", "depth.tiff", top_k=3)["image"][0]
>>> c.verify(before="a.scan", after="b.scan")["results"][0]["outcome"]
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any


class ServiceError(RuntimeError):
    """The service answered with an error: ``status``, its message and the request ``field`` it names."""

    def __init__(self, status: int, message: str, field: str | None = None) -> None:
        super().__init__(f"{status}: {message}" + (f" (field {field!r})" if field else ""))
        self.status, self.message, self.field = status, message, field


class Client:
    """Calls the service; 503 (queue full), 504 and connection errors are retried ``retries``
    times with a growing pause (the server's ``Retry-After`` when it gives one); 4xx are not."""

    def __init__(self, url: str = "http://127.0.0.1:8000", token: str | None = None, timeout: float = 10.0,
                 retries: int = 3, backoff: float = 0.2, transport: Any = None) -> None:
        import httpx

        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.http = httpx.Client(base_url=url, headers=headers, timeout=timeout, transport=transport)
        self.retries, self.backoff = retries, backoff

    def close(self) -> None:
        self.http.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _call(self, method: str, path: str, **kw: Any) -> Any:
        import httpx

        for attempt in range(self.retries + 1):
            try:
                r = self.http.request(method, path, **kw)
            except (httpx.ConnectError, httpx.ReadError, httpx.RemoteProtocolError, httpx.TimeoutException):
                if attempt == self.retries:
                    raise
                time.sleep(self.backoff * 2**attempt)
                continue
            if r.status_code in (503, 504) and attempt < self.retries:
                time.sleep(float(r.headers.get("Retry-After", self.backoff * 2**attempt)))
                continue
            if r.status_code >= 400:
                try:
                    body = r.json()
                except ValueError:
                    body = {"error": r.text}
                raise ServiceError(r.status_code, body.get("error", r.text), body.get("field"))
            return r.json() if "json" in r.headers.get("content-type", "") else r.text
        raise AssertionError("unreachable")

    @staticmethod
    def _file(path: str | Path) -> tuple[str, bytes]:
        p = Path(path)
        return p.name, p.read_bytes()

    def models(self) -> dict:
        return self._call("GET", "/v1/models")

    def grasp(self, rgb: str | Path, depth: str | Path, top_k: int = 5, depth_scale: float | None = None,
              intrinsics: dict | None = None, camera_pose: Any = None) -> dict:
        import json

        data: dict[str, Any] = {"top_k": str(top_k)}
        if depth_scale is not None:
            data["depth_scale"] = str(depth_scale)
        if intrinsics is not None:
            data["intrinsics"] = json.dumps(intrinsics)
        if camera_pose is not None:
            data["camera_pose"] = json.dumps(camera_pose if isinstance(camera_pose, dict) else
                                             {"T_robot_camera": [list(map(float, r)) for r in camera_pose]})
        return self._call("POST", "/v1/grasp", files={"rgb": self._file(rgb), "depth": self._file(depth)}, data=data)

    def verify(self, before: str | Path | None = None, after: str | Path | None = None,
               table: str | Path | None = None) -> dict:
        files = {"table": self._file(table)} if table is not None else {
            "before": self._file(before), "after": self._file(after)}
        return self._call("POST", "/v1/verify", files=files)

    def material(self, image: str | Path) -> dict:
        return self._call("POST", "/v1/material", files={"image": self._file(image)})

    def points(self, image: str | Path) -> dict:
        return self._call("POST", "/v1/points", files={"image": self._file(image)})
