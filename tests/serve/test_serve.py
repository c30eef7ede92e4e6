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
    gate, taken = threading.Event(), threading.Event()

    def slow(batch):
        taken.set()
        gate.wait(5)
        return [{"ok": True} for _ in batch]

    b = Batcher("slow", slow, ServeSettings(queue_size=2, max_batch=1), Metrics())
    first = b.submit(1)  # taken by the worker, which then waits at the gate
    assert taken.wait(10)  # waited for, not slept on: a loaded machine may start the worker late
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
    for junk in ("/nope", "/v1/../etc/passwd", "/x" * 50):  # unknown paths: a 404, counted under one label
        r = client.get(junk)
        assert r.status_code == 404 and r.json()["error"]
    text = client.get("/metrics").text
    assert 'graspkit_requests_total{endpoint="other",status="404"}' in text and "/nope" not in text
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


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_no_request_is_lost_when_workers_are_killed_during_load(tmp_path):
    """`graspkit serve --workers 2` under load while a worker is killed (-9) twice: the supervisor
    starts a new worker each time, and every request ends answered or with a clear error (the
    client retries what a dying worker dropped); none hangs or vanishes."""
    import os
    import signal
    import time
    from concurrent.futures import ThreadPoolExecutor

    import httpx

    from graspkit.client import Client, ServiceError

    port = _free_port()
    photo = np.random.default_rng(0).integers(0, 255, (80, 80, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "p.png"), photo)
    proc = _serve(port, "--workers", "2")
    base = f"http://127.0.0.1:{port}"

    def workers_seen(n=12):
        pids = set()
        for _ in range(n):  # a new connection each time: the kernel spreads them over the workers
            with httpx.Client(base_url=base, timeout=30, trust_env=False) as c:
                pids.add(c.get("/healthz").json()["pid"])
        return pids

    def one(i):
        c = Client(base, retries=60, backoff=0.1, timeout=5)
        try:
            return ("ok", c.material(tmp_path / "p.png")["material"])
        except ServiceError as exc:
            return ("error", str(exc))
        except httpx.HTTPError as exc:
            return ("error", type(exc).__name__)
        finally:
            c.close()

    try:
        Client(base, retries=200, backoff=0.25).models()  # up
        killed = set()
        with ThreadPoolExecutor(4) as pool:
            futures = [pool.submit(one, i) for i in range(40)]
            for _ in range(2):
                time.sleep(0.5)
                victim = min(workers_seen() - killed)
                os.kill(victim, signal.SIGKILL)
                killed.add(victim)
            outcomes = [f.result(timeout=180) for f in futures]  # none may hang
        deadline = time.time() + 120
        while time.time() < deadline and len(workers_seen() - killed) < 2:
            time.sleep(1)  # the supervisor brings the pool back to 2 workers
        alive = workers_seen(20) - killed
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    assert len(outcomes) == 40 and all(kind in ("ok", "error") for kind, _ in outcomes)
    assert sum(kind == "ok" for kind, _ in outcomes) >= 36, outcomes  # the other worker and the retries carry on
    assert len(alive) == 2 and not alive & killed, (alive, killed)
    assert proc.returncode in (0, -signal.SIGTERM)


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


def test_an_upload_without_a_length_is_counted_as_it_arrives(predictors):
    # chunked transfer: no Content-Length to refuse up front, so the bytes are counted
    with TestClient(create_app(ServeSettings(max_body_mb=0.01), {"material": predictors["material"]})) as c:
        boundary = "b0undary"
        def body():
            yield (f"--{boundary}\r\nContent-Disposition: form-data; name=\"image\"; filename=\"x.png\"\r\n"
                   "Content-Type: image/png\r\n\r\n").encode()
            for _ in range(40):
                yield b"\0" * 1000
            yield f"\r\n--{boundary}--\r\n".encode()
        r = c.post("/v1/material", content=body(), headers={"content-type": f"multipart/form-data; boundary={boundary}"})
        assert r.status_code == 413 and r.json()["field"] == "body" and "0.01 MB" in r.json()["error"]


@pytest.mark.slow
def _start_in_thread(server) -> threading.Thread:
    """Run the uvicorn ``server`` in a daemon thread; back once it accepts connections (up to 30 s:
    a loaded machine starts uvicorn slowly)."""
    import time

    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(600):
        if server.started:
            break
        time.sleep(0.05)
    assert server.started, "uvicorn did not start within 30 s"
    return thread


def test_a_slow_client_gets_408_and_does_not_block_others(predictors):
    """A real server: one client sends its headers and 10 bytes of a 1000-byte body, then stalls;
    it is answered 408 within the upload timeout while another client is served meanwhile."""
    import socket
    import time

    import httpx
    import uvicorn

    port = _free_port()
    app = create_app(ServeSettings(upload_timeout_s=1.0), {"material": predictors["material"]})
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = _start_in_thread(server)
    try:
        slow = socket.create_connection(("127.0.0.1", port), timeout=10)
        slow.sendall(b"POST /v1/material HTTP/1.1\r\nHost: x\r\nContent-Type: multipart/form-data; boundary=b\r\n"
                     b"Content-Length: 1000\r\n\r\n--b\r\nConte")
        t0 = time.perf_counter()
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", trust_env=False, timeout=5) as c:
            assert c.get("/healthz").status_code == 200  # served while the slow one stalls
        answer = slow.recv(4096).decode()
        waited = time.perf_counter() - t0
        while "\r\n\r\n" in answer and len(answer.split("\r\n\r\n", 1)[1]) < int(
                answer.lower().split("content-length:")[1].split("\r\n")[0]):
            answer += slow.recv(4096).decode()  # the body may come in a packet of its own
        slow.close()
        assert answer.startswith("HTTP/1.1 408"), answer
        assert '"field":"body"' in answer.replace(" ", "") and 0.5 < waited < 5, waited
    finally:
        server.should_exit = True
        thread.join(timeout=10)


def test_openapi_publishes_each_answer_and_the_error_schema(client):
    spec = client.get("/openapi.json").json()
    names = {"/v1/grasp": "GraspAnswer", "/v1/verify": "VerifyAnswer", "/v1/material": "MaterialResult",
             "/v1/points": "PointsAnswer", "/v1/scene/plan": "PlanAnswer"}
    for path, name in names.items():
        responses = spec["paths"][path]["post"]["responses"]
        assert responses["200"]["content"]["application/json"]["schema"]["$ref"].endswith("/" + name), path
        assert responses["422"]["content"]["application/json"]["schema"]["$ref"].endswith("/Error"), path
    verdict = spec["components"]["schemas"]["VerifyResult"]["properties"]  # the contract's own dataclass
    assert {"before_seq", "after_seq", "p_failure", "outcome", "threshold", "reason"} <= set(verdict)


def test_an_answer_that_breaks_its_schema_is_a_500_not_a_wrong_answer(predictors):
    class Broken:  # a material model whose results lack their fields: a server bug, not the client's fault
        config = predictors["material"].config
        input_shape = predictors["material"].input_shape
        backend = "torch"

        def check_input(self, image):
            pass

        def predict_many(self, images):
            class R:
                def to_dict(self):
                    return {"material": 3}
            return [R() for _ in images]

    photo = np.random.default_rng(0).integers(0, 255, (40, 40, 3), dtype=np.uint8)
    ok, png = cv2.imencode(".png", photo)
    with TestClient(create_app(ServeSettings(), {"material": Broken()}), raise_server_exceptions=False) as c:
        r = c.post("/v1/material", files={"image": ("p.png", png.tobytes())})
        assert r.status_code == 500 and "Traceback" not in r.text


def test_grasp_in_the_robot_frame_and_other_depth_encodings(client, predictors, scene, tmp_path):
    from graspkit.grasp.predict import predict_arrays, predict_files, read_rgb
    from graspkit.io.pointcloud import read_depth_image

    d, view = scene
    H, W = view.stereo_depth.shape
    cam = {"fx": 500.0, "fy": 500.0, "cx": (W - 1) / 2, "cy": (H - 1) / 2, "width": W, "height": H}
    pose = {"T_robot_camera": [[1, 0, 0, 0.4], [0, -1, 0, 0.0], [0, 0, -1, 0.8], [0, 0, 0, 1]]}
    (tmp_path / "cam.json").write_text(json.dumps(cam))
    (tmp_path / "pose.json").write_text(json.dumps(pose))
    r = _post(client, "/v1/grasp", {"rgb": ("rgb.png", d / "rgb.png"), "depth": ("depth.png", d / "depth.png")},
              {"top_k": "3", "intrinsics": json.dumps(cam), "camera_pose": json.dumps(pose)})
    assert r.status_code == 200, r.text
    want = predict_files(predictors["grasp"], d / "rgb.png", d / "depth.png", tmp_path / "cam.json",
                         tmp_path / "pose.json", top_k=3)
    got = r.json()
    assert got["frame"] == "robot" and got["robot"] and len(got["robot"]) == len(want["robot"])
    for a, b in zip(got["robot"], want["robot"]):
        assert a["position"] == pytest.approx(b["position"]) and a["approach"] == pytest.approx(b["approach"])

    metres = read_depth_image(d / "depth.png").astype(np.float32)
    cv2.imwrite(str(tmp_path / "depth.tiff"), metres)                       # float TIFF in metres
    np.save(tmp_path / "depth.npy", metres)                                 # .npy in metres, no pickle
    cv2.imwrite(str(tmp_path / "half_mm.png"), np.round(metres / 0.0005).astype(np.uint16))  # 0.5 mm units
    rgb = read_rgb(d / "rgb.png")
    for name, data, scale in (("depth.tiff", "depth.tiff", None), ("blob", "depth.npy", None),
                              ("half_mm.png", "half_mm.png", "0.0005")):
        r = _post(client, "/v1/grasp", {"rgb": ("rgb.png", d / "rgb.png"), "depth": (name, tmp_path / data)},
                  {"top_k": "3", **({"depth_scale": scale} if scale else {})})
        assert r.status_code == 200, (name, r.text)
        depth = read_depth_image(tmp_path / data, float(scale) if scale else None).astype(np.float32)
        assert r.json()["image"] == predict_arrays(predictors["grasp"], rgb, depth, top_k=3)["image"], name


def test_verify_takes_binary_scans_and_answers_as_for_text_scans(client, predictors, tmp_path):
    from graspkit.io.container_scans import write_scan_file
    from graspkit.sim.container import SimConfig, simulate_sequence

    scans, _ = simulate_sequence(3, 7, SimConfig(picks=(1, 1)))
    for name, scan in (("a", scans[0]), ("b", scans[1])):
        write_scan_file(tmp_path / f"{name}.scan", scan)
        write_scan_file(tmp_path / f"{name}.npz", scan)
    text = _post(client, "/v1/verify", {"before": ("a.scan", tmp_path / "a.scan"), "after": ("b.scan", tmp_path / "b.scan")})
    binary = _post(client, "/v1/verify", {"before": ("x", tmp_path / "a.npz"), "after": ("y", tmp_path / "b.npz")})
    assert text.status_code == binary.status_code == 200, binary.text
    assert binary.json() == text.json() == {"results": [predictors["verify"].predict((scans[0], scans[1])).to_dict()]}
    crlf = {k: (f"{k}.scan", (tmp_path / f"{n}.scan").read_bytes().replace(b"\n", b"\r\n"))
            for k, n in (("before", "a"), ("after", "b"))}  # Windows line ends read as the CLI reads them
    assert _post(client, "/v1/verify", crlf).json() == text.json()
    bad = _post(client, "/v1/verify", {"before": ("a.npz", b"PK\x03\x04 nothing"), "after": ("b.npz", tmp_path / "b.npz")})
    assert bad.status_code == 422 and bad.json()["field"] == "before" and "binary scan" in bad.json()["error"]


@pytest.mark.slow
def test_shutdown_drains_a_request_in_flight(predictors):
    """The server is told to stop while a request is inside the model (held at a gate): it stops
    taking new connections, lets that request finish with its real answer, then exits."""
    import time
    from concurrent.futures import ThreadPoolExecutor

    import httpx
    import uvicorn

    real = predictors["material"]
    inside, gate = threading.Event(), threading.Event()

    class Held:  # the real material model, held at a gate once a request is inside it
        config, input_shape, backend = real.config, real.input_shape, real.backend

        def check_input(self, image):
            real.check_input(image)

        def predict_many(self, images):
            inside.set()
            gate.wait(10)
            return real.predict_many(images)

    port = _free_port()
    app = create_app(ServeSettings(), {"material": Held()})
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning",
                                           timeout_graceful_shutdown=10))
    thread = _start_in_thread(server)
    photo = np.random.default_rng(0).integers(0, 255, (40, 40, 3), dtype=np.uint8)
    png = cv2.imencode(".png", photo[:, :, ::-1])[1].tobytes()  # cv2 writes BGR
    with ThreadPoolExecutor(1) as pool:
        pending = pool.submit(lambda: httpx.post(f"http://127.0.0.1:{port}/v1/material", timeout=20,
                                                 files={"image": ("p.png", png)}, trust_env=False))
        assert inside.wait(10)
        server.should_exit = True      # what SIGTERM does
        time.sleep(0.5)
        assert thread.is_alive()       # still draining: the request is not answered yet
        gate.set()
        r = pending.result(timeout=20)
    thread.join(timeout=15)
    assert r.status_code == 200 and r.json() == real.predict(photo).to_dict()
    assert not thread.is_alive()
