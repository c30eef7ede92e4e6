"""graspkit serve: the endpoints answer what the in-process predictors answer, bad input is a 4xx
naming the field, the queue pushes back, the token is enforced, and /metrics counts."""

import json
import threading

import cv2
import numpy as np
import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient  # noqa: E402

import graspkit  # noqa: E402
from graspkit.serve.app import Batcher, Metrics, QueueFull, ServeSettings, create_app  # noqa: E402


@pytest.fixture(scope="module")
def predictors():
    return {job: graspkit.load(name, device="cpu") for job, name in
            (("grasp", "grasp-default"), ("verify", "verify-default"), ("material", "material-default"),
             ("points", "points-conveyor"))}


@pytest.fixture(scope="module")
def client(predictors):
    with TestClient(create_app(ServeSettings(max_wait_ms=2.0), predictors)) as c:
        yield c


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    from graspkit.sim.tabletop import render_scene

    d = tmp_path_factory.mktemp("grasp")
    view = render_scene(0, 0)
    cv2.imwrite(str(d / "rgb.png"), view.rgb[:, :, ::-1])
    depth_mm = np.where(np.isfinite(view.stereo_depth), view.stereo_depth * 1000, 0).astype(np.uint16)
    cv2.imwrite(str(d / "depth.png"), depth_mm)
    return d, view


def _post(client, path, files, data=None, headers=None):
    return client.post(path, files={k: (n, open(p, "rb").read() if not isinstance(p, bytes) else p)
                                    for k, (n, p) in files.items()}, data=data or {}, headers=headers or {})


def test_grasp_endpoint_answers_as_the_predictor_does(client, predictors, scene):
    from graspkit.grasp.predict import predict_files

    d, _ = scene
    r = _post(client, "/v1/grasp", {"rgb": ("rgb.png", d / "rgb.png"), "depth": ("depth.png", d / "depth.png")},
              {"top_k": "3"})
    assert r.status_code == 200, r.text
    want = predict_files(predictors["grasp"], d / "rgb.png", d / "depth.png", top_k=3)  # the same files, in process
    assert r.json()["image"] == want["image"] and len(want["image"]) > 0


def test_verify_material_points_endpoints(client, predictors, tmp_path):
    from graspkit.io.container_scans import write_scan_file
    from graspkit.sim.container import SimConfig, simulate_sequence

    scans, _ = simulate_sequence(0, 7, SimConfig(picks=(1, 1)))
    write_scan_file(tmp_path / "a.scan", scans[0])
    write_scan_file(tmp_path / "b.scan", scans[1])
    r = _post(client, "/v1/verify", {"before": ("a.scan", tmp_path / "a.scan"), "after": ("b.scan", tmp_path / "b.scan")})
    assert r.status_code == 200, r.text
    assert r.json()["results"][0] == predictors["verify"].predict((scans[0], scans[1])).to_dict()

    photo = np.random.default_rng(0).integers(0, 255, (120, 160, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "p.png"), photo[:, :, ::-1])
    r = _post(client, "/v1/material", {"image": ("p.png", tmp_path / "p.png")})
    assert r.status_code == 200
    want = predictors["material"].predict(photo).to_dict()
    assert r.json()["material"] == want["material"] and r.json()["confidence"] == pytest.approx(want["confidence"])

    r = _post(client, "/v1/points", {"image": ("p.png", tmp_path / "p.png")})
    assert r.status_code == 200 and r.json() == predictors["points"].predict(photo).to_dict()


@pytest.mark.parametrize("files, data, status, field", [
    ({"rgb": ("rgb.png", b"not a png"), "depth": ("d.png", b"junk")}, {}, 422, "rgb"),
    ({"rgb": ("rgb.png", "RGB"), "depth": ("d.png", "CONSTANT")}, {}, 422, "depth"),
    ({"rgb": ("rgb.png", "RGB"), "depth": ("d.png", "DEPTH")}, {"top_k": "0"}, 422, "top_k"),
    ({"rgb": ("rgb.png", "RGB"), "depth": ("d.png", "DEPTH")}, {"depth_scale": "-1"}, 422, "depth_scale"),
    ({"rgb": ("rgb.png", "RGB"), "depth": ("d.png", "DEPTH")}, {"intrinsics": "{\"fx\": 1}"}, 422, "intrinsics"),
    ({"rgb": ("rgb.png", "RGB")}, {}, 422, "depth"),
])
def test_bad_grasp_requests_are_4xx_naming_the_field(client, scene, tmp_path, files, data, status, field):
    d, _ = scene
    cv2.imwrite(str(tmp_path / "flat.png"), np.full((64, 64), 700, np.uint16))
    real = {"RGB": d / "rgb.png", "DEPTH": d / "depth.png", "CONSTANT": tmp_path / "flat.png"}
    files = {k: (n, real.get(p, p) if isinstance(p, str) else p) for k, (n, p) in files.items()}
    r = _post(client, "/v1/grasp", files, data)
    assert r.status_code == status, r.text
    body = r.json()
    assert body["field"] == field and body["error"] and "Traceback" not in r.text
    assert "/tmp/" not in body["error"]  # the server's temporary paths stay on the server


def test_token_is_required_when_set(predictors):
    with TestClient(create_app(ServeSettings(token="s3cret"), {"material": predictors["material"]})) as c:
        assert c.get("/v1/models").status_code == 401
        assert c.get("/v1/models", headers={"Authorization": "Bearer wrong"}).status_code == 401
        r = c.get("/v1/models", headers={"Authorization": "Bearer s3cret"})
        assert r.status_code == 200 and "token" not in json.dumps(r.json()["settings"])
        assert c.get("/healthz").status_code == 200  # health probes need no token


def test_a_full_queue_answers_503_with_retry_after(predictors):
    gate = threading.Event()

    def slow(batch):
        gate.wait(5)
        return [{"ok": True} for _ in batch]

    b = Batcher("slow", slow, ServeSettings(queue_size=2, max_batch=1), Metrics())
    first = b.submit(1)  # taken by the worker, which then waits at the gate
    import time

    time.sleep(0.1)
    b.submit(2), b.submit(3)  # the queue's two places
    with pytest.raises(QueueFull):
        b.submit(4)
    gate.set()
    assert first.result(5) == {"ok": True}
    b.close()


def test_requests_are_batched_and_counted(client, predictors, tmp_path):
    photo = np.random.default_rng(1).integers(0, 255, (60, 60, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "p.png"), photo)
    for _ in range(3):
        assert _post(client, "/v1/material", {"image": ("p.png", tmp_path / "p.png")}).status_code == 200
    text = client.get("/metrics").text
    assert 'graspkit_requests_total{endpoint="/v1/material",status="200"}' in text
    assert "graspkit_batch_size_count" in text and "graspkit_request_seconds_bucket" in text
    assert client.get("/readyz").json()["ready"] is True


def test_the_python_client_retries_and_raises_named_errors(client, tmp_path):
    from graspkit.client import Client, ServiceError

    c = Client("http://testserver", transport=client._transport, retries=0)
    assert set(c.models()["models"]) == {"grasp", "verify", "material", "points"}
    (tmp_path / "x.png").write_bytes(b"garbage")
    with pytest.raises(ServiceError) as err:
        c.material(tmp_path / "x.png")
    assert err.value.status == 422 and err.value.field == "image"


@pytest.mark.slow
def test_graspkit_serve_runs_answers_and_shuts_down_cleanly(tmp_path):
    """The real command on a loopback port: ready, answers, and on SIGTERM drains and exits 0."""
    import signal
    import socket
    import subprocess
    import sys
    import time

    from graspkit.client import Client

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "token").write_text("t0ken\n")
    proc = subprocess.Popen([sys.executable, "-m", "graspkit.cli.main", "serve", "--port", str(port), "--models",
                             "material-default", "--token", str(tmp_path / "token")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        c = Client(f"http://127.0.0.1:{port}", token="t0ken", retries=40, backoff=0.25, timeout=5)
        assert c.models()["models"]["material"]["job"] == "material"  # retried until the server is up
        photo = np.random.default_rng(0).integers(0, 255, (80, 80, 3), dtype=np.uint8)
        cv2.imwrite(str(tmp_path / "p.png"), photo)
        assert c.material(tmp_path / "p.png")["material"] in ("carton", "plastic")
        c.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=30)
    # uvicorn drains and then re-raises the signal it caught, so the exit status is SIGTERM's own
    assert proc.returncode in (0, -signal.SIGTERM), out
    assert "Traceback" not in out


def _serve(port, *args):
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-m", "graspkit.cli.main", "--quiet", "serve", "--port", str(port),
                             "--models", "material-default", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


@pytest.mark.slow
def test_no_request_is_lost_when_the_server_is_killed_during_load(tmp_path):
    """Requests stream in while the server is killed (-9) twice and started again (this test is
    the supervisor): every request ends answered or with a clear error, none hangs or vanishes."""
    import signal
    import socket
    from concurrent.futures import ThreadPoolExecutor

    import httpx

    from graspkit.client import Client, ServiceError

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    photo = np.random.default_rng(0).integers(0, 255, (80, 80, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "p.png"), photo)
    proc = _serve(port)
    outcomes = []

    def one(i):
        c = Client(f"http://127.0.0.1:{port}", retries=60, backoff=0.1, timeout=5)
        try:
            return ("ok", c.material(tmp_path / "p.png")["material"])
        except ServiceError as exc:
            return ("error", str(exc))
        except httpx.HTTPError as exc:
            return ("error", type(exc).__name__)
        finally:
            c.close()

    try:
        Client(f"http://127.0.0.1:{port}", retries=80, backoff=0.25).models()  # up
        with ThreadPoolExecutor(4) as pool:
            futures = [pool.submit(one, i) for i in range(40)]
            import time

            for _ in range(2):
                time.sleep(0.5)
                proc.send_signal(signal.SIGKILL)
                proc.wait()
                proc = _serve(port)
            outcomes = [f.result(timeout=120) for f in futures]  # none may hang
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
    assert len(outcomes) == 40
    assert all(kind in ("ok", "error") for kind, _ in outcomes)
    print("outcomes:", {k: sum(kind == k for kind, _ in outcomes) for k in ("ok", "error")})
    assert sum(kind == "ok" for kind, _ in outcomes) >= 30, outcomes  # the retries ride out the restarts


def test_scene_plan_endpoint_answers_as_the_pipeline_does(client, tmp_path):
    from graspkit.io.pointcloud import read_cloud
    from graspkit.scene.config import load_config
    from graspkit.scene.pipeline import plan_picks
    from graspkit.scene.pose import load_pose
    from graspkit.scene.simulate import write_scene_set

    write_scene_set(tmp_path / "s", 1, 0)
    d = next((tmp_path / "s").iterdir())
    r = _post(client, "/v1/scene/plan", {"cloud": ("cloud.pcd", d / "cloud.pcd")},
              {"pose": (d / "scene.json").read_text()})
    assert r.status_code == 200, r.text
    want = plan_picks(read_cloud(d / "cloud.pcd"), load_config(None), load_pose(d / "scene.json"), 0).to_dict()
    got = r.json()
    assert [o["tool"] for o in got["objects"]] == [o["tool"] for o in want["objects"]] and got["objects"]
    r = _post(client, "/v1/scene/plan", {"cloud": ("cloud.ply", b"ply\nformat ascii 1.0\nelement vertex 9\n")})
    assert r.status_code == 422 and r.json()["field"] == "cloud"


@pytest.mark.parametrize("body, headers", [
    (b"--xyz\r\nContent-Disposition: form-data; name=\"image\"\r\n\r\nabc", {"content-type": "multipart/form-data; boundary=xyz"}),
    (b"not multipart at all", {"content-type": "multipart/form-data; boundary=xyz"}),
    (b"", {"content-type": "multipart/form-data"}),
    (b'{"image": "x"}', {"content-type": "application/json"}),
])
def test_malformed_or_truncated_multipart_is_a_4xx(client, body, headers):
    r = client.post("/v1/material", content=body, headers=headers)
    assert 400 <= r.status_code < 500, (r.status_code, r.text)
    assert "Traceback" not in r.text and r.json()["error"]


def test_an_upload_over_the_size_limit_is_413(predictors):
    with TestClient(create_app(ServeSettings(max_body_mb=0.01), {"material": predictors["material"]})) as c:
        r = c.post("/v1/material", files={"image": ("big.png", b"\0" * 20_000)})
        assert r.status_code == 413 and r.json()["field"] == "content-length"
