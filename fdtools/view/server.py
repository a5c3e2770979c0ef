"""The viewer's HTTP server: static page + a small JSON/binary API over read-only stores.

Everything is served from the stores on demand: the catalogue (datasets, splits, sequence table),
faces and templates, frames in windows of at most ``MAX_WINDOW_FRAMES`` (``/api/frames?start=&stop=``)
and audio as a WAV with HTTP Range support, so the browser seeks without the server ever loading a
whole sequence. Rig datasets whose channels name shapes of a blendshape head (``--basis``, by default
:func:`fdtools.basis.readers.default_basis_path`) are also served posed on it (``/api/head/faces``,
``/api/head/template``, ``/api/head/frames``: vertices evaluated per window). The server binds 127.0.0.1 only,
answers only requests addressed to a loopback name (``Host:`` 127.0.0.1, localhost or [::1], so a web
page cannot reach it through DNS rebinding), closes connections idle for ``IDLE_TIMEOUT_S`` and serves at
most ``MAX_CONNECTIONS`` at once (the stores it reads refuse symlinks leading out of them).
"""

from __future__ import annotations

import json
import mimetypes
import struct
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

import numpy as np

from fdtools.errors import StoreError
from fdtools.store import layout as L

HOST = "127.0.0.1"
STATIC_DIR = Path(__file__).with_name("static")
MAX_WINDOW_FRAMES = 1024   # frames in one /api/frames answer (and at most MAX_WINDOW_BYTES)
MAX_WINDOW_BYTES = 32 << 20
WAV_HEADER_BYTES = 44
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "[::1]"})
IDLE_TIMEOUT_S = 30
MAX_CONNECTIONS = 32


class RequestError(Exception):
    def __init__(self, status: HTTPStatus, message: str) -> None:
        super().__init__(message)
        self.status = status


def wav_header(n_samples: int, rate: int) -> bytes:
    """Header of a mono 16-bit PCM WAV of ``n_samples`` samples."""
    data_bytes = 2 * n_samples
    return (b"RIFF" + struct.pack("<I", 36 + data_bytes) + b"WAVE" + b"fmt " + struct.pack("<IHHIIHH", 16, 1, 1, rate, 2 * rate, 2, 16)
            + b"data" + struct.pack("<I", data_bytes))


class ViewerData:
    """Read-only access to the stores the viewer shows (store 0 first; the others hold predictions to compare)."""

    def __init__(self, paths: list[str | Path], *, basis: str | Path | None = None, head: bool = True) -> None:
        from fdtools.store.reader import open_store

        if not paths:
            raise StoreError("the viewer needs at least one store")
        self.stores = [open_store(p) for p in paths]
        self._lock = threading.Lock()  # zarr objects are shared between request threads
        from functools import lru_cache

        from fdtools.basis import read_basis

        self._basis_path, self._head = basis, head
        self._load_basis = lru_cache(maxsize=2)(read_basis)  # one read of the head for every rig dataset
        if basis is not None and head:
            self._load_basis(basis)  # a bad --basis fails at start, not on the first request
        self._posed: dict[tuple[int, str], Any] = {}

    def posed(self, store: int, name: str):
        """(basis, binding) that poses rig dataset ``name`` on a head, or None (see :func:`fdtools.basis.model.preview_binding`)."""
        key = (store, name)
        if key not in self._posed:
            ds = self.dataset(store, name)
            posed = None
            if self._head and ds.kind == "rig" and ds.channel_names:
                from fdtools.basis.model import preview_binding

                posed = preview_binding(ds.channel_names, self._basis_path, load=self._load_basis)
            self._posed[key] = posed
        return self._posed[key]

    def dataset(self, store: int, name: str):
        if not 0 <= store < len(self.stores):
            raise RequestError(HTTPStatus.NOT_FOUND, f"no store {store}")
        if name not in self.stores[store].datasets:
            raise RequestError(HTTPStatus.NOT_FOUND, f"store {store} has no dataset {name!r}")
        return self.stores[store][name]

    def sequence(self, store: int, dataset: str, name: str):
        ds = self.dataset(store, dataset)
        if name not in ds._index:
            raise RequestError(HTTPStatus.NOT_FOUND, f"{dataset} has no sequence {name!r}")
        return ds.sequence(name)

    def catalog(self) -> dict[str, Any]:
        from fdtools.render.rig import preview_groups

        stores = []
        with self._lock:
            for i, store in enumerate(self.stores):
                datasets = []
                for ds in store:
                    table = ds.table
                    names = ds.channel_names
                    datasets.append({
                        "name": ds.name, "kind": ds.kind, "fps": ds.fps, "units": ds.units, "n_channels": ds.n_channels,
                        "n_vertices": ds.n_vertices, "has_faces": ds.faces is not None, "subjects": ds.subjects,
                        "channel_names": names,
                        "preview_groups": preview_groups(names, ds.channel_groups) if ds.kind == "rig" and names else {},
                        "head": self._head_info(i, ds.name),
                        "splits": ds.splits,
                        "sequences": [{"name": str(r.name), "subject": str(r.subject), "sentence": r.sentence or "",
                                       "frames": int(r.frame_count), "audio": int(r.audio_count)} for r in table.itertuples()],
                    })
                stores.append({"id": i, "path": str(store.path), "label": Path(str(store.path)).stem, "datasets": datasets})
        return {"stores": stores, "audio_rate": L.AUDIO_SAMPLE_RATE, "max_window_frames": MAX_WINDOW_FRAMES}

    def _head_info(self, store: int, name: str) -> dict[str, Any] | None:
        posed = self.posed(store, name)
        if posed is None or posed[0].faces is None:
            return None
        return {"source": posed[0].source, "n_vertices": posed[0].n_vertices}

    def _posed_or_404(self, store: int, dataset: str):
        posed = self.posed(store, dataset)
        if posed is None or posed[0].faces is None:
            raise RequestError(HTTPStatus.NOT_FOUND, f"{dataset} has no head to pose")
        return posed

    def head_faces(self, store: int, dataset: str) -> bytes:
        with self._lock:
            return np.ascontiguousarray(self._posed_or_404(store, dataset)[0].faces, dtype="<u4").tobytes()

    def head_template(self, store: int, dataset: str) -> bytes:
        with self._lock:
            return np.ascontiguousarray(self._posed_or_404(store, dataset)[0].neutral, dtype="<f4").tobytes()

    def head_frames(self, store: int, dataset: str, sequence: str, start: int, stop: int) -> tuple[bytes, int, int, int]:
        """Rig frames [start, stop) posed on the head: vertices as little-endian float32 (window-limited like frames)."""
        with self._lock:
            basis, binding = self._posed_or_404(store, dataset)
            seq = self.sequence(store, dataset, sequence)
            channels = 3 * basis.n_vertices
            limit = max(1, min(MAX_WINDOW_FRAMES, MAX_WINDOW_BYTES // (4 * channels)))
            start = max(0, min(start, seq.n_frames))
            stop = max(start, min(stop, seq.n_frames, start + limit))
            weights = binding.shape_weights(seq.read_frames(start, stop))
            vertices = weights @ basis.deltas.reshape(basis.n_shapes, -1) + basis.neutral.reshape(-1)
        return np.ascontiguousarray(vertices, dtype="<f4").tobytes(), start, stop, channels

    def faces(self, store: int, dataset: str) -> bytes:
        with self._lock:
            ds = self.dataset(store, dataset)
            if ds.faces is None:
                raise RequestError(HTTPStatus.NOT_FOUND, f"{dataset} has no faces")
            return np.ascontiguousarray(ds.faces, dtype="<u4").tobytes()

    def template(self, store: int, dataset: str, sequence: str) -> bytes:
        with self._lock:
            seq = self.sequence(store, dataset, sequence)
            if seq.dataset.kind != "vertex":
                raise RequestError(HTTPStatus.BAD_REQUEST, f"{dataset} is a rig dataset")
            template = seq.template if seq.template is not None else seq.read_frames(0, 1).reshape(-1, 3)
            return np.ascontiguousarray(template, dtype="<f4").tobytes()

    def frames(self, store: int, dataset: str, sequence: str, start: int, stop: int) -> tuple[bytes, int, int, int]:
        """Frames [start, stop) as little-endian float32, clipped to the sequence and to the window limit."""
        with self._lock:
            seq = self.sequence(store, dataset, sequence)
            channels = seq.dataset.n_channels
            limit = max(1, min(MAX_WINDOW_FRAMES, MAX_WINDOW_BYTES // (4 * channels)))
            start = max(0, min(start, seq.n_frames))
            stop = max(start, min(stop, seq.n_frames, start + limit))
            data = seq.read_frames(start, stop)
        return np.ascontiguousarray(data, dtype="<f4").tobytes(), start, stop, channels

    def audio_size(self, store: int, dataset: str, sequence: str) -> int:
        with self._lock:
            return WAV_HEADER_BYTES + 2 * self.sequence(store, dataset, sequence).n_samples

    def audio_bytes(self, store: int, dataset: str, sequence: str, first: int, last: int) -> bytes:
        """Bytes [first, last] (inclusive, as in HTTP ranges) of the sequence's audio as 16-bit WAV."""
        with self._lock:
            seq = self.sequence(store, dataset, sequence)
            header = wav_header(seq.n_samples, L.AUDIO_SAMPLE_RATE)
            out = bytearray(header[first:last + 1]) if first < WAV_HEADER_BYTES else bytearray()
            if last >= WAV_HEADER_BYTES:
                lo = max(first, WAV_HEADER_BYTES) - WAV_HEADER_BYTES
                hi = last + 1 - WAV_HEADER_BYTES
                s0, s1 = lo // 2, (hi + 1) // 2
                pcm = (np.clip(seq.read_audio(s0, s1), -1.0, 1.0) * 32767).astype("<i2").tobytes()
                out += pcm[lo - 2 * s0:hi - 2 * s0]
        return bytes(out)


def host_is_loopback(host: str | None) -> bool:
    """Whether a ``Host:`` header names this machine's loopback (with or without a port)."""
    if not host:
        return False
    host = host.strip().lower()
    name = host[:host.find("]") + 1] if host.startswith("[") else host.partition(":")[0]
    port = host[len(name):]
    if port and not (port.startswith(":") and port[1:].isdigit()):
        return False
    return name in LOOPBACK_HOSTS


def _int(query: dict[str, list[str]], key: str, default: int | None = None) -> int:
    values = query.get(key)
    if not values:
        if default is None:
            raise RequestError(HTTPStatus.BAD_REQUEST, f"missing parameter {key!r}")
        return default
    try:
        return int(values[0])
    except ValueError:
        raise RequestError(HTTPStatus.BAD_REQUEST, f"parameter {key!r} must be an integer, got {values[0]!r}") from None


def _str(query: dict[str, list[str]], key: str) -> str:
    values = query.get(key)
    if not values:
        raise RequestError(HTTPStatus.BAD_REQUEST, f"missing parameter {key!r}")
    return values[0]


class ViewerHandler(BaseHTTPRequestHandler):
    server: "ViewerServer"
    protocol_version = "HTTP/1.1"
    timeout = IDLE_TIMEOUT_S  # socket timeout: an idle or trickling connection is closed

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - stdlib signature
        if self.server.verbose:
            super().log_message(format, *args)

    def _send(self, status: HTTPStatus, body: bytes, content_type: str, headers: dict[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def _json(self, document: Any, status: HTTPStatus = HTTPStatus.OK) -> None:
        self._send(status, json.dumps(document).encode(), "application/json")

    def do_HEAD(self) -> None:  # noqa: N802 - stdlib naming
        self.do_GET()

    def do_GET(self) -> None:  # noqa: N802 - stdlib naming
        url = urlparse(self.path)
        query = parse_qs(url.query)
        data = self.server.data
        try:
            if not host_is_loopback(self.headers.get("Host")):
                raise RequestError(HTTPStatus.FORBIDDEN, "the viewer answers only requests for 127.0.0.1, localhost or [::1]")
            if url.path in ("/", "/index.html"):
                self._static("index.html")
            elif url.path.startswith("/static/"):
                self._static(url.path[len("/static/"):])
            elif url.path == "/favicon.ico":
                self._send(HTTPStatus.NO_CONTENT, b"", "image/x-icon")
            elif url.path == "/api/catalog":
                self._json(data.catalog())
            elif url.path == "/api/faces":
                self._send(HTTPStatus.OK, data.faces(_int(query, "store", 0), _str(query, "dataset")), "application/octet-stream")
            elif url.path == "/api/template":
                body = data.template(_int(query, "store", 0), _str(query, "dataset"), _str(query, "sequence"))
                self._send(HTTPStatus.OK, body, "application/octet-stream")
            elif url.path == "/api/frames":
                body, start, stop, channels = data.frames(_int(query, "store", 0), _str(query, "dataset"), _str(query, "sequence"),
                                                          _int(query, "start"), _int(query, "stop"))
                self._send(HTTPStatus.OK, body, "application/octet-stream",
                           {"X-Start": str(start), "X-Stop": str(stop), "X-Channels": str(channels)})
            elif url.path == "/api/head/faces":
                self._send(HTTPStatus.OK, data.head_faces(_int(query, "store", 0), _str(query, "dataset")), "application/octet-stream")
            elif url.path == "/api/head/template":
                self._send(HTTPStatus.OK, data.head_template(_int(query, "store", 0), _str(query, "dataset")), "application/octet-stream")
            elif url.path == "/api/head/frames":
                body, start, stop, channels = data.head_frames(_int(query, "store", 0), _str(query, "dataset"), _str(query, "sequence"),
                                                               _int(query, "start"), _int(query, "stop"))
                self._send(HTTPStatus.OK, body, "application/octet-stream",
                           {"X-Start": str(start), "X-Stop": str(stop), "X-Channels": str(channels)})
            elif url.path == "/api/audio":
                self._audio(query)
            else:
                raise RequestError(HTTPStatus.NOT_FOUND, f"no such page {url.path}")
        except RequestError as err:
            self._json({"error": str(err)}, err.status)
        except StoreError as err:
            self._json({"error": str(err)}, HTTPStatus.NOT_FOUND)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser gave up on a request (e.g. a superseded audio range)

    def _static(self, relative: str) -> None:
        root = STATIC_DIR.resolve()
        path = (root / relative).resolve()
        if root not in path.parents or not path.is_file():
            raise RequestError(HTTPStatus.NOT_FOUND, f"no static file {relative}")
        content_type = "text/javascript" if path.suffix == ".js" else (mimetypes.guess_type(path.name)[0] or "application/octet-stream")
        self._send(HTTPStatus.OK, path.read_bytes(), content_type)

    def _audio(self, query: dict[str, list[str]]) -> None:
        store, dataset, sequence = _int(query, "store", 0), _str(query, "dataset"), _str(query, "sequence")
        data = self.server.data
        size = data.audio_size(store, dataset, sequence)
        first, last, status = 0, size - 1, HTTPStatus.OK
        header = self.headers.get("Range")
        if header and header.startswith("bytes="):
            spec = header[len("bytes="):].split(",")[0].strip()
            a, _, b = spec.partition("-")
            try:
                if a:
                    first, last = int(a), (int(b) if b else size - 1)
                else:  # a suffix range: the last N bytes
                    first, last = max(0, size - int(b)), size - 1
            except ValueError:
                raise RequestError(HTTPStatus.BAD_REQUEST, f"bad Range header {header!r}") from None
            if first >= size or first > last:
                self._send(HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE, b"", "audio/wav", {"Content-Range": f"bytes */{size}"})
                return
            last = min(last, size - 1, first + (4 << 20) - 1)  # at most 4 MB per answer; the browser asks again
            status = HTTPStatus.PARTIAL_CONTENT
        body = data.audio_bytes(store, dataset, sequence, first, last)
        headers = {"Accept-Ranges": "bytes"}
        if status == HTTPStatus.PARTIAL_CONTENT:
            headers["Content-Range"] = f"bytes {first}-{last}/{size}"
        self._send(status, body, "audio/wav", headers)


class ViewerServer(ThreadingHTTPServer):
    """The viewer bound to 127.0.0.1:``port`` (0 picks a free port); ``url`` is the page's address."""

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, data: ViewerData, port: int = 8765, *, verbose: bool = False) -> None:
        self.data = data
        self.verbose = verbose
        self._slots = threading.BoundedSemaphore(MAX_CONNECTIONS)
        super().__init__((HOST, int(port)), ViewerHandler)

    def process_request(self, request: Any, client_address: Any) -> None:
        """A thread per connection, at most MAX_CONNECTIONS of them: one more is closed at once."""
        if not self._slots.acquire(blocking=False):
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._slots.release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._slots.release()

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.server_address[1]}/"


def start_viewer(stores: list[str | Path], port: int = 0, *, verbose: bool = False, basis: str | Path | None = None,
                 head: bool = True) -> tuple[ViewerServer, threading.Thread]:
    """Start the viewer in a background thread (for scripts and tests); stop it with ``server.shutdown()``."""
    server = ViewerServer(ViewerData(stores, basis=basis, head=head), port, verbose=verbose)
    thread = threading.Thread(target=server.serve_forever, name="fdtools-view", daemon=True)
    thread.start()
    return server, thread
