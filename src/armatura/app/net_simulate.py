"""``armatura net simulate``: many avatar streams through one relay on loopback, measured.

:func:`simulate` starts a relay (``armatura serve --port 0`` as a child process with a secret
of its own, stopped with SIGTERM at the end) or uses the one at ``server``, joins ``clients``
clients on 127.0.0.1 (:func:`armatura.app.net_clients.run_clients`, one asyncio loop in this
process) and has each stream its own trace of a shared capture (:mod:`armatura.app.net_streams`:
client ``i`` takes capture ``i mod len(captures)`` from its own start, its sends spread over
the packet interval) at ``rate`` Hz for ``seconds``, as keyframes of ``mode``. Each client
applies its own network on the way out (:func:`armatura.net.channel.transmit`, seeded by
``(seed, i)``): a lost packet is never written, the others leave late by the half-normal
jitter. The relay's own loss and delay on loopback are what they are.

What is measured (:class:`SimulateFigures`):

- **bytes per avatar per second**: the codec packet bytes each client wrote, over the seconds
  (lost packets are not written); the wire figure adds the ``STREAM`` kind byte and the
  websocket frame header of each message (2 bytes + the 4-byte client mask under 126 bytes).
- **latency**: a receiver's ``time.time()`` when a relay frame reaches it minus the sender's
  just before it wrote that packet, found by ``(sender, sequence)`` (the sequence is read from
  the packet's header bits 12-27, without decoding); every entry of every receiver, to 0.1 ms.
  **End to end** counts from the instant the packet was sampled instead, so it also holds the
  simulated jitter. **Sender lag**: how late the one sender task wrote a packet.
- **disconnects**: clients whose connection ended before the run did.
- **server CPU**: the server's own ``process_time`` from its counters (the ``STATS`` message)
  before the first packet and after the last; its share of one core over that window. For a
  child server also its whole CPU time from ``/proc`` (start-up included) where there is one.
- **receivers**: :data:`OBSERVERS` clients each keep every packet of :data:`WATCHED` senders
  of their room with the arrival times; after the run each such stream is played back offline
  through a :class:`~armatura.net.playback.SnapshotBuffer` on that real arrival timeline, as
  :func:`armatura.net.evaluate.evaluate_playback` does, and scored against the sender's
  truth at the render times (MPJPE in cm, jitter ratio), over the last :data:`SCORED` s of
  frames after :data:`WARMUP` s.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import math
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from armatura._checks import positive
from armatura.app.bundled import bundled_motion
from armatura.app.net_clients import ClientsResult, Outgoing, run_clients
from armatura.app.serve import read_secret
from armatura.errors import ArmaturaError, ParseError, ValidationError
from armatura.net.channel import Channel, transmit
from armatura.net.snapshot import Mode
from armatura.net.tokens import make_token

if TYPE_CHECKING:  # the captures, the VR solver and the evaluation load in 1.3 s: when used
    from armatura.app.net_streams import Source

__all__ = [
    "MAX_CLIENTS", "MAX_ROOM", "MAX_SECONDS", "OBSERVERS", "WATCHED", "SimulateFigures",
    "simulate",
]  # fmt: skip

MAX_CLIENTS = 1000
"""Clients of one run."""
MAX_ROOM = 256
"""Clients of one room (the relay's default :attr:`~armatura.net.relay.Limits.max_room`)."""
MAX_SECONDS = 600.0
"""Seconds of one run."""
MAX_RATE = 120.0
"""Packets per second per client (the relay's default cap is 200 messages per second)."""
OBSERVERS = 2
"""Clients that keep whole streams for the offline playback."""
WATCHED = 2
"""Senders each observer keeps."""
WARMUP = 1.0
"""Seconds of a played-back stream not scored (the clock estimate settling)."""
RENDER_RATE = 90.0
"""Frames per second of the offline playback."""
SCORED = 10.0
"""Seconds of each played-back stream that are scored: its last ones (the tracked mode's
solver runs once per frame, about a millisecond)."""
_READY_TIMEOUT = 30.0  # s for a child server to print its address
_DRAIN = 0.5  # s after the last departure for frames in flight


@dataclass(frozen=True, slots=True)
class SimulateFigures:
    """What :func:`simulate` measured (module docstring); times in ms unless named ``_s``."""

    clients: int
    rooms: int
    seconds: float
    mode: str
    rate: float
    loss: float
    jitter_ms: float
    anonymous: bool
    server: str
    server_started: bool
    flush_ms: float
    captures: tuple[str, ...]
    packet_bytes: float
    packets_per_avatar_per_s: float
    bytes_per_avatar_per_s: float
    kbit_per_avatar: float
    wire_bytes_per_avatar_per_s: float
    received_bytes_per_client_per_s: float
    frames_per_client_per_s: float
    deliveries: int
    latency_ms_p50: float
    latency_ms_p99: float
    latency_ms_max: float
    end_to_end_ms_p50: float
    end_to_end_ms_p99: float
    sender_lag_ms_p99: float
    disconnects: int
    disconnect_reasons: tuple[str, ...]
    server_drops: int
    server_cpu_s: float
    server_cpu_share: float
    server_cpu_total_s: float | None
    client_cpu_s: float
    client_cpu_share: float
    machine_busy_cores: float | None
    window_s: float
    observed_streams: int
    receiver_mpjpe_cm: float
    receiver_jitter_ratio: float
    receiver_mpjpe_cm_worst: float
    receiver_jitter_ratio_worst: float
    server_counters: dict[str, Any]

    def as_json(self) -> dict[str, Any]:
        """The figures as one JSON object (NaN as null)."""

        def clean(value: Any) -> Any:
            if isinstance(value, float) and not math.isfinite(value):
                return None
            if isinstance(value, dict):
                return {k: clean(v) for k, v in value.items()}
            if isinstance(value, list | tuple):
                return [clean(v) for v in value]
            return value

        out: dict[str, Any] = clean(asdict(self))
        return out

    def summary(self) -> list[str]:
        """The figures as lines of text."""
        where = "started here" if self.server_started else "given"
        rooms = "one room" if self.rooms == 1 else f"{self.rooms} rooms"
        lines = [
            f"{self.clients} clients x {self.seconds:g} s in {rooms}, {self.mode} at "
            f"{self.rate:g} Hz{' (anonymous body)' if self.anonymous else ''}, loss "
            f"{100 * self.loss:g}%, jitter {self.jitter_ms:g} ms (client side); server "
            f"{self.server} ({where}, flush {self.flush_ms:g} ms)",
            f"sent: {self.packet_bytes:.1f} B per packet, {self.packets_per_avatar_per_s:.1f} "
            f"packets/s, {self.bytes_per_avatar_per_s:.0f} B/s per avatar "
            f"({self.kbit_per_avatar:.2f} kbit/s), {self.wire_bytes_per_avatar_per_s:.0f} B/s "
            f"on the wire; each client received {self.received_bytes_per_client_per_s / 1e3:.1f}"
            f" kB/s in {self.frames_per_client_per_s:.0f} relay frames/s",
            f"latency (write -> receiver) p50 {self.latency_ms_p50:.1f} ms, p99 "
            f"{self.latency_ms_p99:.1f} ms, max {self.latency_ms_max:.1f} ms over "
            f"{self.deliveries} deliveries; end to end (sampled -> receiver) p50 "
            f"{self.end_to_end_ms_p50:.1f} ms, p99 {self.end_to_end_ms_p99:.1f} ms; sender lag "
            f"p99 {self.sender_lag_ms_p99:.1f} ms",
            f"disconnects {self.disconnects} of {self.clients}; server drops {self.server_drops}",
            f"server CPU {self.server_cpu_s:.2f} s over {self.window_s:.1f} s "
            f"({100 * self.server_cpu_share:.0f}% of a core); clients (this process) "
            f"{self.client_cpu_s:.2f} s ({100 * self.client_cpu_share:.0f}%)"
            + (
                f"; the machine {self.machine_busy_cores:.2f} cores busy (every process)"
                if self.machine_busy_cores is not None
                else ""
            ),
            f"receivers ({self.observed_streams} streams played back at {RENDER_RATE:g} Hz): "
            f"MPJPE {self.receiver_mpjpe_cm:.2f} cm (worst {self.receiver_mpjpe_cm_worst:.2f}), "
            f"jitter ratio {self.receiver_jitter_ratio:.2f} "
            f"(worst {self.receiver_jitter_ratio_worst:.2f})",
        ]
        lines += [f"  disconnect: {r}" for r in self.disconnect_reasons[:3]]
        return lines


# --- the child server -------------------------------------------------------------------------


@dataclass
class _Child:
    process: subprocess.Popen[str]
    url: str
    stderr: Any


def _cpu_of(pid: int) -> float | None:
    """The CPU seconds (user + system) of process ``pid`` from ``/proc``, or None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _die_with_parent(parent: int) -> Callable[[], None] | None:
    """On Linux, a ``preexec_fn`` that asks the kernel to SIGTERM the child when ``parent``
    (this process) dies, even killed hard (``prctl(PR_SET_PDEATHSIG)``; a parent already gone
    ends the child at once); None elsewhere."""
    if not sys.platform.startswith("linux"):
        return None

    def arm() -> None:
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
        if os.getppid() != parent:
            os._exit(1)

    return arm


@contextlib.contextmanager
def _child_server(flush: float | None) -> Iterator[tuple[_Child, bytes]]:
    """``armatura serve --port 0`` with a fresh secret; stopped (SIGTERM, then kill) on exit,
    whatever happens inside, and (Linux) when this process dies without running that."""
    import armatura

    with tempfile.TemporaryDirectory(prefix="armatura-sim-") as folder:
        secret = secrets.token_hex(32).encode()
        path = Path(folder) / "secret"
        path.write_bytes(secret)
        path.chmod(0o600)
        env = dict(os.environ)
        src = str(Path(armatura.__file__).resolve().parents[1])
        env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        command = [
            sys.executable,
            "-m",
            "armatura",
            "serve",
            "--secret-file",
            str(path),
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--max-clients",
            str(MAX_CLIENTS + 24),
        ]
        if flush is not None:
            command += ["--flush", repr(flush)]  # fmt: skip
        with (Path(folder) / "stderr").open("w+") as err:
            # the child dies with this process: a simulation killed hard (SIGKILL, an OOM
            # kill, a CI timeout) leaves no relay listening behind it
            process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=err, text=True,
                                       env=env, stdin=subprocess.DEVNULL,
                                       preexec_fn=_die_with_parent(os.getpid()))  # fmt: skip
            try:
                line: list[str] = []
                reader = threading.Thread(target=lambda: line.append(process.stdout.readline()),  # type: ignore[union-attr]
                                          daemon=True)  # fmt: skip
                reader.start()
                reader.join(_READY_TIMEOUT)
                first = line[0].strip() if line else ""
                if not first.startswith("listening on ws://"):
                    err.seek(0)
                    tail = [x for x in err.read().splitlines() if x.strip()][-1:] or ["no output"]
                    raise ArmaturaError(f"armatura serve did not start: {tail[0]}")
                yield _Child(process, first.split()[-1], err), secret
            finally:
                _stop(process)


def _stop(process: subprocess.Popen[str]) -> None:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(10.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(5.0)
    if process.stdout is not None:
        process.stdout.close()


def _final_counters(child: _Child) -> dict[str, Any]:
    """SIGTERM the child and read the counters it prints as it stops."""
    import json

    process = child.process
    process.send_signal(signal.SIGTERM)
    try:
        out, _ = process.communicate(timeout=10.0)
    except subprocess.TimeoutExpired:
        process.kill()
        out, _ = process.communicate()
    for line in reversed(out.splitlines()):
        with contextlib.suppress(ValueError):
            value = json.loads(line)
            if isinstance(value, dict):
                return value
    return {}


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt while inside (so the child is stopped, not orphaned)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(_signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# --- the offline playback of the observers' streams -------------------------------------------


def _score(
    source: Source, packets: Sequence[bytes], arrivals: Sequence[float], sampled: np.ndarray
) -> tuple[float, float]:
    """(MPJPE cm, jitter ratio) of one received stream played back on its arrival timeline
    (the receiver's clock: seconds of this process) against the sender's truth; NaN for a
    stream too short to score."""
    from armatura.net.codec import Decoder
    from armatura.net.evaluate import SenderStream, play, score
    from armatura.net.playback import SnapshotBuffer

    if len(packets) < 4:
        return math.nan, math.nan
    decoder, buffer = Decoder(), SnapshotBuffer()
    snaps = [decoder.decode(bytes(p)) for p in packets]
    arrival = np.asarray(arrivals, dtype=np.float64)
    first = float(arrival[0])
    local = np.arange(first, float(arrival[-1]) + buffer.delay + 0.05, 1.0 / RENDER_RATE)
    shown = play(buffer, snaps, arrival, local)
    r = shown.render
    keep = (
        (local >= max(first + WARMUP, float(local[-1]) - SCORED))
        & (r >= sampled[0])
        & (r <= sampled[-1])
    )
    if keep.sum() < 4:
        return math.nan, math.nan
    # a held frame repeats its render time; the tracked solver wants increasing times, so
    # each repeat is stamped 1 us after the previous frame (its state is the held one)
    step = 1e-6 * np.arange(int(keep.sum()))  # t_k = max(r_k, t_(k-1) + 1 us), vectorized
    stamps = np.maximum.accumulate(r[keep] - step) + step
    tracked = source.swings is not None
    stream = SenderStream(source.skeleton, source.pose, source.mode, source.times,
                          source.positions, source.rotations, source.swings)  # fmt: skip
    err, ratio = score(
        stream, r[keep], shown.positions[keep], shown.rotations[keep], stamps=stamps,
        shown_swings=shown.swings[keep] if tracked else None,
    )  # fmt: skip
    return 100.0 * float(err.mean()), ratio


# --- the run ----------------------------------------------------------------------------------


def _check(
    clients: int, rooms: int, seconds: float, mode: str, rate: float, loss: float, jitter: float
) -> None:
    for name, value, low, high in (("clients", clients, 2, MAX_CLIENTS), ("rooms", rooms, 1,
                                   MAX_CLIENTS // 2)):  # fmt: skip
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise ValidationError(f"{name}: expected an integer in [{low}, {high}], got {value!r}")
    if clients < 2 * rooms or math.ceil(clients / rooms) > MAX_ROOM:
        raise ValidationError(
            f"rooms: expected 2 to {MAX_ROOM} clients per room, got {clients} clients in "
            f"{rooms} room(s)"
        )
    if not 0.0 < positive(seconds, "seconds") <= MAX_SECONDS:
        raise ValidationError(f"seconds: expected at most {MAX_SECONDS:g}, got {seconds:g}")
    if mode not in ("tracked", "full"):
        raise ValidationError(f"mode: expected tracked or full, got {mode!r}")
    if not 1.0 <= positive(rate, "rate") <= MAX_RATE:
        raise ValidationError(f"rate: expected 1 to {MAX_RATE:g} packets per second, got {rate:g}")
    if not 0.0 <= positive(loss, "loss", zero=True) <= 0.5:
        raise ValidationError(f"loss: expected a share in [0, 0.5], got {loss:g}")
    if not 0.0 <= positive(jitter, "jitter", zero=True) <= 0.5:
        raise ValidationError(f"jitter: expected 0 to 0.5 s, got {jitter:g}")


def _observers(clients: int, rooms: int) -> dict[int, list[int]]:
    """Observer ``o`` (the first clients) keeps the last senders of its room."""
    out: dict[int, list[int]] = {}
    taken: set[int] = set()
    for o in range(min(OBSERVERS, clients - 1)):
        mates = [j for j in range(clients - 1, -1, -1)
                 if j != o and j % rooms == o % rooms and j not in taken][:WATCHED]  # fmt: skip
        taken.update(mates)
        if mates:
            out[o] = mates
    return out


def simulate(
    *,
    clients: int,
    seconds: float,
    mode: str = "tracked",
    loss: float = 0.05,
    jitter: float = 0.03,
    rate: float = 30.0,
    server: str | None = None,
    secret_file: str | os.PathLike[str] | None = None,
    seed: int = 0,
    captures: Sequence[str | os.PathLike[str]] = (),
    anonymous: bool = False,
    rooms: int = 1,
    flush: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> SimulateFigures:
    """Run ``clients`` clients through a relay for ``seconds`` and measure (module docstring).
    ``server`` (``ws://127.0.0.1:PORT``) with ``secret_file`` uses a running relay, else one
    is started (``flush``: its flush interval, s; default the server's). ``captures``: BVH
    files (default: the bundled CMU walk)."""
    _check(clients, rooms, seconds, mode, rate, loss, jitter)
    if (server is None) != (secret_file is None):
        raise ValidationError("server: give both `server` and `secret_file`, or neither")
    if server is not None and not server.startswith(("ws://", "wss://")):
        raise ValidationError(f"server: expected a ws:// address, got {server!r}")
    if server is not None and flush is not None:
        raise ValidationError("flush: sets the started server's interval; not with `server`")
    if flush is not None and not 0.0001 <= positive(flush, "flush") <= 1.0:
        raise ValidationError(f"flush: expected 0.0001 to 1 s, got {flush:g}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValidationError(f"seed: expected an integer >= 0, got {seed!r}")
    say = progress or (lambda _line: None)
    paths = [Path(c) for c in captures] or [bundled_motion()]
    for path in paths:  # before the slow imports: a wrong name fails at once
        if path.suffix.lower() != ".bvh":
            raise ValidationError(
                f"{path}: expected a .bvh motion capture file, got {path.suffix!r}"
            )
        if not path.is_file():
            raise ParseError(path, "no such file")
    secret = read_secret(secret_file) if secret_file is not None else None
    channel = Channel(latency=0.0, jitter=jitter, loss=loss)

    # the streams: capture i mod C, each client from its own start
    count = math.floor(seconds * rate - 1e-9) + 1
    span = 1.0 / rate * count
    from armatura.app.net_streams import grid_packets, load_source

    kind: Mode = "full" if mode == "full" else "tracked"
    sources = [load_source(p, kind, after=span + 1.0, anonymous=anonymous) for p in paths]
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    streams: list[Outgoing] = []
    sample_times: list[np.ndarray] = []
    phase = np.arange(clients) / clients / rate  # the sends spread over one interval
    grids = []
    for source in sources:
        grid = math.floor(source.duration * rate) + count
        grids.append(grid_packets(source, grid, rate))
    for m in range(clients):
        c = m % len(sources)
        first = math.floor(((m // len(sources)) * golden % 1.0) * sources[c].duration * rate)
        sampled = phase[m] + np.arange(count) / rate
        delivery = transmit(sampled, channel, rng=np.random.default_rng([seed, m]))
        streams.append(Outgoing(grids[c][first : first + count], sampled, delivery.arrival,
                                first))  # fmt: skip
        sample_times.append((first + np.arange(count)) / rate)
    say(f"{clients} streams of {count} packets ready")
    observe = _observers(clients, rooms)

    def tokens(key: bytes) -> list[str]:
        now = time.time()
        return [make_token(key, f"sim{i % rooms}", ttl=seconds + 300.0, now=now)
                for i in range(clients)]  # fmt: skip

    async def go(url: str, key: bytes) -> ClientsResult:
        coroutine = run_clients(url, tokens(key), streams, observe=observe, seconds=seconds,
                                drain=_DRAIN)  # fmt: skip
        return await asyncio.wait_for(coroutine, seconds + 120.0)

    child_cpu: float | None = None
    final: dict[str, Any] = {}
    stopped = math.nan
    with _sigterm_as_interrupt():
        if server is not None and secret is not None:
            url = server
            result = _run(go(url, secret), url)
        else:
            with _child_server(flush) as (child, key):
                url = child.url
                say(f"server {url} started")
                result = _run(go(url, key), url)
                child_cpu = _cpu_of(child.process.pid)
                stopped = time.time()
                final = _final_counters(child)
    say("scoring the observed streams")
    return _figures(result, sources, sample_times, clients=clients, rooms=rooms,
                    seconds=seconds, mode=mode, rate=rate, loss=loss, jitter=jitter,
                    anonymous=anonymous, url=url, started=server is None, paths=paths,
                    child_cpu=child_cpu, final=final, stopped=stopped)  # fmt: skip


def _run(coroutine: Any, url: str) -> ClientsResult:
    try:
        result: ClientsResult = asyncio.run(coroutine)
    except OSError as exc:
        raise ArmaturaError(f"{url}: cannot connect ({exc.strerror or exc})") from None
    except TimeoutError:
        raise ArmaturaError(f"{url}: the run did not finish in time") from None
    return result


def _figures(
    r: ClientsResult,
    sources: Sequence[Source],
    sample_times: Sequence[np.ndarray],
    *,
    clients: int,
    rooms: int,
    seconds: float,
    mode: str,
    rate: float,
    loss: float,
    jitter: float,
    anonymous: bool,
    url: str,
    started: bool,
    paths: Sequence[Path],
    child_cpu: float | None,
    final: dict[str, Any],
    stopped: float,
) -> SimulateFigures:
    sent = np.asarray(r.packets_sent, dtype=np.float64)
    packet_bytes = np.asarray(r.packet_bytes, dtype=np.float64)
    mean_size = float(packet_bytes.sum() / max(sent.sum(), 1.0))
    header = 6 if mean_size + 1 < 126 else 8  # a client's websocket frame: 2 (or 4) + mask 4
    scores = []
    for (_, s), (packets, arrivals) in r.observed.items():
        scores.append(_score(sources[s % len(sources)], packets, arrivals, sample_times[s]))
    mpjpe = np.array([m for m, _ in scores], dtype=np.float64)
    ratio = np.array([j for _, j in scores], dtype=np.float64)
    ok = np.isfinite(mpjpe) & np.isfinite(ratio)
    before, after, window = r.stats_before, r.stats_after, r.stats_window
    if "cpu_seconds" not in after and "cpu_seconds" in final:  # the child's counters at exit
        after, window = final, stopped - r.stats_asked
    server_cpu = float(after.get("cpu_seconds", math.nan)) - float(
        before.get("cpu_seconds", math.nan)
    )
    counters = final or after
    flush = r.limits.get("flush_interval")
    reasons = tuple(x for x in r.disconnected if x is not None)  # the first 10 are reported
    return SimulateFigures(
        clients=clients, rooms=rooms, seconds=seconds, mode=mode, rate=rate, loss=loss,
        jitter_ms=1000.0 * jitter, anonymous=anonymous, server=url, server_started=started,
        flush_ms=1000.0 * flush if isinstance(flush, int | float) else math.nan,
        captures=tuple(p.name for p in paths),
        packet_bytes=mean_size,
        packets_per_avatar_per_s=float(sent.mean() / seconds),
        bytes_per_avatar_per_s=float(packet_bytes.mean() / seconds),
        kbit_per_avatar=float(packet_bytes.mean() / seconds * 8.0 / 1000.0),
        wire_bytes_per_avatar_per_s=float((packet_bytes + (1 + header) * sent).mean() / seconds),
        received_bytes_per_client_per_s=float(np.mean(r.frame_bytes) / seconds),
        frames_per_client_per_s=float(np.mean(r.frames_received) / seconds),
        deliveries=r.latency.total,
        latency_ms_p50=1000.0 * r.latency.percentile(50),
        latency_ms_p99=1000.0 * r.latency.percentile(99),
        latency_ms_max=1000.0 * r.latency.top,
        end_to_end_ms_p50=1000.0 * r.end_to_end.percentile(50),
        end_to_end_ms_p99=1000.0 * r.end_to_end.percentile(99),
        sender_lag_ms_p99=1000.0 * r.sender_lag.percentile(99),
        disconnects=len(reasons), disconnect_reasons=reasons[:10],
        server_drops=int(counters.get("dropped", 0)),
        server_cpu_s=server_cpu,
        server_cpu_share=server_cpu / window if window > 0 else math.nan,
        server_cpu_total_s=child_cpu,
        client_cpu_s=r.client_cpu,
        client_cpu_share=r.client_cpu / r.duration if r.duration > 0 else math.nan,
        machine_busy_cores=r.machine_busy,
        window_s=window,
        observed_streams=int(ok.sum()),
        receiver_mpjpe_cm=float(mpjpe[ok].mean()) if ok.any() else math.nan,
        receiver_jitter_ratio=float(ratio[ok].mean()) if ok.any() else math.nan,
        receiver_mpjpe_cm_worst=float(mpjpe[ok].max()) if ok.any() else math.nan,
        receiver_jitter_ratio_worst=float(ratio[ok].max()) if ok.any() else math.nan,
        server_counters={k: v for k, v in counters.items() if k != "drops"}
        | {"drops": {k: v for k, v in (counters.get("drops") or {}).items() if v}},
    )  # fmt: skip
