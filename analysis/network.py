"""Communication networks: graphs, Laplacians, schedules and persistency of excitation (Sec. 2.2.3).

Laplacians are (n, n) arrays; schedules are stacks ``L`` of shape (m, n, n) held for durations
``dt`` of shape (m,): graph ``L[k]`` is active on ``[s_k, s_k + dt[k])`` with
``s_k = dt[:k].sum()``.  A schedule is plain data, the pair ``(L, dt)`` (the named tuple
:class:`Schedule`).

The QoS of the network is the pair (mu, T) of the PE-like condition (2.14),

    (1/n) (1/T) int_t^{t+T} Q L(tau) Q^T dtau >= mu I_{n-1}   for all t >= 0,

computed exactly by :func:`pe_mu`; :func:`qos_estimate` is the sliding-window estimate
mu_hat(t) of (4.29) and :func:`scan_window` the choice of T for the rate mu/(4T) of Remark 10.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dpotrf as _dpotrf
from scipy.linalg.lapack import dsyevr as _dsyevr
from scipy.sparse.csgraph import connected_components

from analysis.errors import FleetcertError, MissionError
from analysis.text_files import DATA_MAX_BYTES, read_text

if TYPE_CHECKING:
    from analysis.missions.model import Mission

Edge = tuple[int, int]
Array = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Window integrals evaluated per batch in :func:`pe_mu` (bounds memory to ~50 MB at n = 50).
_BYTES_PER_BATCH = 50_000_000


#: largest magnitude of a time in a network log (that of a mission's numbers,
#: ``analysis.missions.schema.MAX_MAGNITUDE``)
LOG_MAX_TIME = 1e12


class NetworkLogError(FleetcertError, ValueError):
    """A network log file is wrong; the message names file, line and what was expected."""


# --------------------------------------------------------------------------------------------
# Graphs
# --------------------------------------------------------------------------------------------


def laplacian(n: int, edges: Iterable[Edge]) -> NDArray[np.float64]:
    """Laplacian L = D - A of the undirected graph on vertices 0..n-1 with these edges."""
    L = np.zeros((n, n))
    for i, j in edges:
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise ValueError(f"edge ({i}, {j}) is not an edge between two of vertices 0..{n - 1}")
        if L[i, j] != 0.0:
            continue
        L[i, j] = L[j, i] = -1.0
        L[i, i] += 1.0
        L[j, j] += 1.0
    return L


def coordination_projection(
    n: int, rotation: NDArray[np.float64] | None = None
) -> NDArray[np.float64]:
    """A matrix Q in R^{(n-1) x n} with Q 1_n = 0 and Q Q^T = I (Eq. (2.14), Appendix B.2).

    The rows are the normalized Helmert contrasts; ``rotation`` (an orthogonal (n-1) x (n-1)
    matrix) gives another valid Q, so that results can be checked not to depend on the choice.
    """
    if n < 2:
        raise ValueError(f"a fleet needs n >= 2 vehicles for coordination, got n = {n}")
    Q = np.zeros((n - 1, n))
    for k in range(1, n):
        Q[k - 1, :k] = 1.0
        Q[k - 1, k] = -float(k)
        Q[k - 1] /= np.sqrt(k * (k + 1.0))
    if rotation is not None:
        Q = rotation @ Q
    return Q


def projection_or_default(n: int, Q: ArrayLike | None = None) -> NDArray[np.float64]:
    """``Q`` checked against Q 1 = 0, Q Q^T = I (Eq. (2.14)), or the default Q when ``None``."""
    if Q is None:
        return coordination_projection(n)
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (n - 1, n):
        raise ValueError(f"Q must have shape ({n - 1}, {n}), got {Q.shape}")
    if np.max(np.abs(Q.sum(axis=1))) > 1e-9 or np.max(np.abs(Q @ Q.T - np.eye(n - 1))) > 1e-9:
        raise ValueError("Q must satisfy Q 1 = 0 and Q Q^T = I (Eq. (2.14))")
    return Q


def adjacency(n: int, edges: Iterable[Edge]) -> Array:
    """Adjacency matrix A (0/1, symmetric) of the undirected graph on vertices 0..n-1."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer number of vehicles, got {n!r}")
    A = np.zeros((n, n))
    for i, j in edges:
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise ValueError(f"edge ({i}, {j}) is not an edge between two of vertices 0..{n - 1}")
        A[i, j] = A[j, i] = 1.0
    return A


def degree(A: ArrayLike) -> Array:
    """Degree matrix D = diag(A 1) of adjacency matrices A (..., n, n), so that L = D - A."""
    A = _square_stack(A, "A")
    return np.einsum("...i,ij->...ij", A.sum(axis=-1), np.eye(A.shape[-1]))


def edge_list(L: ArrayLike, atol: float = 0.0) -> list[Edge]:
    """Edges (i, j), i < j, of the graph of a Laplacian: the pairs with |L[i, j]| > atol."""
    L = _square_stack(L, "L")
    if L.ndim != 2:
        raise ValueError(f"L must be one (n, n) Laplacian, got shape {L.shape}")
    i, j = np.nonzero(np.triu(np.abs(L) > atol, k=1))
    return [(int(a), int(b)) for a, b in zip(i, j, strict=True)]


def algebraic_connectivity(L: ArrayLike) -> Array | float:
    """Second-smallest eigenvalue lambda_2 of Laplacians L (..., n, n); > 0 iff connected.

    For a Laplacian, lambda_2(L) = lambda_min(Q L Q^T) (Section 4.1.1: the spectrum of
    Q L Q^T is that of L without the eigenvalue 0 of 1_n).
    """
    L = _square_stack(L, "L")
    if L.shape[-1] < 2:
        raise ValueError(f"L must be at least 2 x 2, got shape {L.shape}")
    lam = np.linalg.eigvalsh(L)[..., 1].astype(np.float64, copy=False)
    return float(lam) if lam.ndim == 0 else lam


def is_connected(L: ArrayLike) -> bool | NDArray[np.bool_]:
    """Whether the graph of each Laplacian (..., n, n) is connected (exact, by graph search).

    An edge (i, j) is present where L[i, j] != 0, so weighted Laplacians are judged by their
    support, not by a tolerance on lambda_2.
    """
    L = _square_stack(L, "L")
    flat = L.reshape(-1, *L.shape[-2:])
    out = np.array([connected_components(np.abs(x) > 0.0, directed=False)[0] == 1 for x in flat])
    return bool(out[0]) if L.ndim == 2 else out.reshape(L.shape[:-2])


def union_laplacian(
    L: ArrayLike, dt: ArrayLike, t_start: float, t_end: float, periodic: bool = True
) -> Array:
    """Unweighted Laplacian of the union of the graphs active for a positive time in the window.

    The window is [t_start, t_end]; with ``periodic`` the schedule repeats forever, otherwise
    the window must lie in [0, dt.sum()].  (2.14) holds for some mu > 0 with window T exactly
    when the union graph of every window of length T is connected.
    """
    L, dt, _ = _schedule_arrays(L, dt)
    if not (math.isfinite(t_start) and math.isfinite(t_end) and t_end > t_start):
        raise ValueError(f"need finite t_start < t_end, got t_start={t_start}, t_end={t_end}")
    s = _switch_times(dt)
    if not periodic and (t_start < -_time_tol(s) or t_end > s[-1] + _time_tol(s)):
        raise ValueError(
            f"window [{t_start}, {t_end}] leaves the schedule [0, {s[-1]}]; pass periodic=True "
            "if the schedule repeats"
        )
    active = (_time_in_intervals(s, t_end, periodic) - _time_in_intervals(s, t_start, periodic)) > 0
    A = (np.abs(L[active]) > 0.0).any(axis=0).astype(float)
    np.fill_diagonal(A, 0.0)
    return degree(A) - A


# --------------------------------------------------------------------------------------------
# Schedules
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Schedule:
    """Laplacians ``L`` (m, n, n), graph k held for ``dt[k]`` seconds, starting at t = 0;
    ``periodic``: the schedule repeats forever (else the last graph is held after it ends).
    Unpacks as ``L, dt = schedule`` for the functions that take the two arrays."""

    L: Array
    dt: Array
    periodic: bool = False

    def __iter__(self) -> Iterator[Array]:
        return iter((self.L, self.dt))

    def active(self, t: float | ArrayLike) -> NDArray[np.intp]:
        """Index k of the graph active at time t (a switch at s_k takes effect at s_k)."""
        s = self.times
        tt = np.asarray(t, dtype=float)
        if self.periodic:
            tt = np.mod(tt, s[-1])
        k = np.searchsorted(s, tt + _time_tol(s), side="right") - 1
        return np.clip(k, 0, len(self.dt) - 1)

    @property
    def times(self) -> Array:
        """Switching instants s_0 = 0 < ... < s_m = duration, shape (m + 1,)."""
        return _switch_times(self.dt)

    @property
    def duration(self) -> float:
        """Length of the schedule (one period when it is cycled)."""
        return float(np.sum(self.dt))


def periodic_schedule(
    laplacians: Sequence[ArrayLike] | ArrayLike, dwell: float | ArrayLike, cycles: int = 1
) -> Schedule:
    """One period of the schedule that cycles ``laplacians[k]`` held for ``dwell[k]`` seconds.

    ``dwell`` is one time for all graphs or one per graph; ``cycles`` > 1 writes the period out
    that many times (e.g. to place packet dropouts in a later cycle).  Pass the result to
    :func:`pe_mu` with ``periodic=True`` to let it repeat forever.
    """
    Ls = _square_stack(np.asarray(laplacians, dtype=float), "laplacians")
    if Ls.ndim != 3:
        raise ValueError(f"laplacians must be a sequence of (n, n) Laplacians, got {Ls.shape}")
    dt = np.broadcast_to(np.asarray(dwell, dtype=float), (Ls.shape[0],)).copy()
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
    L, dt, _ = _schedule_arrays(Ls, dt, keep_zero=True)
    return Schedule(np.tile(L, (int(cycles), 1, 1)), np.tile(dt, int(cycles)), periodic=True)


def random_schedule(
    laplacians: Sequence[ArrayLike] | ArrayLike,
    period: float,
    duration: float,
    seed: int | None,
    rule: str = "uniform",
) -> Schedule:
    """Seeded random switching among a topology set, one draw every ``period`` seconds.

    Slots of length ``period`` cover [0, duration] (the last slot is shortened to end at
    ``duration``).  Rules for the graph of each slot:

    - ``"uniform"``: independent and uniform over the set (the active graph may repeat, so a
      graph can stay on for several slots);
    - ``"no-repeat"``: the first slot uniform over the set, every later slot uniform over the
      set without the graph of the previous slot (needs at least two graphs).

    The same ``seed`` gives the same schedule (``numpy.random.default_rng``).
    """
    Ls = _square_stack(np.asarray(laplacians, dtype=float), "laplacians")
    if Ls.ndim != 3 or Ls.shape[0] < 1:
        raise ValueError(f"laplacians must be a non-empty sequence of (n, n), got {Ls.shape}")
    _validate_laplacians(Ls, "laplacians")
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be a positive switching period in s, got {period!r}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a positive time in s, got {duration!r}")
    K = Ls.shape[0]
    m = max(1, math.ceil(duration / period - 1e-9))
    rng = np.random.default_rng(seed)
    if rule == "uniform":
        idx = rng.integers(0, K, size=m)
    elif rule == "no-repeat":
        if K < 2:
            raise ValueError("rule='no-repeat' needs at least two graphs in laplacians")
        steps = rng.integers(1, K, size=m - 1)
        idx = (rng.integers(0, K) + np.concatenate(([0], np.cumsum(steps)))) % K
    else:
        raise ValueError(f"rule must be 'uniform' or 'no-repeat', got {rule!r}")
    dt = np.full(m, float(period))
    dt[-1] = duration - (m - 1) * period
    return Schedule(Ls[idx], dt)


def repeat(schedule: Schedule, cycles: int) -> Schedule:
    """The schedule written out ``cycles`` times in a row."""
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be a positive integer, got {cycles!r}")
    L, dt = schedule
    return Schedule(np.tile(L, (int(cycles), 1, 1)), np.tile(dt, int(cycles)))


_EDGE = re.compile(r"^(\d+)-(\d+)$")


def parse_network_log(text: str, n: int, t_end: float | None = None, source: str = "<log>"):
    """Schedule from the text of a network log; see :func:`schedule_from_log` for the format."""
    if int(n) != n or n < 2:
        raise ValueError(f"n must be an integer number of vehicles >= 2, got {n!r}")
    times: list[float] = []
    graphs: list[Array] = []
    end: float | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        where = f"{source}:{lineno}"
        if end is not None:
            raise NetworkLogError(f"{where}: a record after the 'end' line (line '{raw.strip()}')")
        head, sep, rest = line.partition(",")
        if not sep:
            raise NetworkLogError(
                f"{where}: expected 'time, edge list' (e.g. '0.50, 1-2 2-3'), got '{raw.strip()}'"
            )
        try:
            t = float(head)
        except ValueError:
            raise NetworkLogError(f"{where}: time '{head.strip()}' is not a number") from None
        if not math.isfinite(t):
            raise NetworkLogError(f"{where}: time '{head.strip()}' is not finite")
        if abs(t) > LOG_MAX_TIME:
            raise NetworkLogError(
                f"{where}: time {t:g} s, expected a magnitude up to {LOG_MAX_TIME:g} s"
            )
        if times and t <= times[-1]:
            raise NetworkLogError(f"{where}: time {t} does not increase (previous {times[-1]})")
        tokens = rest.replace(",", " ").split()
        if tokens == ["end"]:
            if not times:
                raise NetworkLogError(f"{where}: 'end' before any record")
            end = t
            continue
        edges: list[Edge] = []
        for tok in tokens:
            mt = _EDGE.match(tok)
            if mt is None:
                raise NetworkLogError(
                    f"{where}: edge '{tok}' is not of the form 'i-j' with vehicle ids 1..{n}"
                )
            i, j = int(mt.group(1)), int(mt.group(2))
            for v in (i, j):
                if not 1 <= v <= n:
                    raise NetworkLogError(f"{where}: vehicle id {v} in '{tok}' is outside 1..{n}")
            if i == j:
                raise NetworkLogError(f"{where}: edge '{tok}' joins vehicle {i} to itself")
            edges.append((i - 1, j - 1))
        times.append(t)
        graphs.append(laplacian(int(n), edges))
    if not times:
        raise NetworkLogError(f"{source}: no records (expected lines 'time, edge list')")
    if end is not None and t_end is not None and abs(end - t_end) > 1e-9 * max(1.0, abs(end)):
        raise NetworkLogError(f"{source}: the log ends at {end} but t_end = {t_end} was given")
    if end is None:
        if t_end is None:
            raise NetworkLogError(
                f"{source}: no 'end' line (e.g. '{times[-1] + 1.0:.2f}, end') and no t_end given,"
                " so the last record has no duration"
            )
        if not t_end > times[-1]:
            raise NetworkLogError(f"{source}: t_end = {t_end} is not after the last record")
        end = float(t_end)
    dt = np.diff(np.append(times, end))
    return Schedule(np.stack(graphs), dt)


def schedule_from_log(file: str | os.PathLike[str], n: int, t_end: float | None = None) -> Schedule:
    """Schedule of a flight-test network log.

    Format (UTF-8 text, one record a line)::

        # comments start with '#'; blank lines are ignored
        # time [s], edges active from this time on (1-based vehicle ids, i-j, space-separated)
        0.00, 1-2 2-3
        0.50, 1-3
        1.00,              <- no link at all from 1.00 s
        1.50, end          <- end of the log

    Times increase strictly; each record holds until the next one.  The last record holds until
    the ``end`` line or, without one, until ``t_end``.  The schedule's t = 0 is the time of the
    first record (a log starting at 12.0 s gives schedule time t = log time - 12.0).  Errors
    name the file and line.
    """
    path = os.fspath(file)
    text = read_text(path, "network log", DATA_MAX_BYTES, NetworkLogError)
    return parse_network_log(text, n, t_end=t_end, source=path)


def incident_edges(n: int, vehicles: Iterable[int]) -> list[Edge]:
    """Every vertex pair (i, j), i < j, with i or j in ``vehicles`` (0-based): the links a
    vehicle dropout removes (pass to :func:`with_dropouts`)."""
    vs = {int(v) for v in vehicles}
    if any(not 0 <= v < n for v in vs):
        raise ValueError(f"vehicles must be indices in 0..{n - 1}, got {sorted(vs)}")
    return [(i, j) for i in range(n) for j in range(i + 1, n) if i in vs or j in vs]


def with_dropouts(
    schedule: Schedule, dropouts: Iterable[tuple[float, float, Iterable[Edge] | None]]
) -> Schedule:
    """The schedule with edges missing during given intervals (packet dropouts).

    Each dropout ``(t_start, t_end, edges)`` removes the edges (0-based vertex pairs, as in
    :func:`laplacian`; ``None`` = every link) from whatever graph is active during
    [t_start, t_end) of the schedule's own timeline [0, duration] (parts outside it are
    ignored).  Dwell intervals are split at the dropout boundaries; weighted edges are removed
    with their weight.
    """
    L0, dt0 = schedule
    L, dt, n = _schedule_arrays(L0, dt0)
    s = _switch_times(dt)
    drops = []
    for d in dropouts:
        try:
            a, b, edges = d
        except (TypeError, ValueError):
            raise ValueError(f"a dropout must be (t_start, t_end, edges), got {d!r}") from None
        if not (math.isfinite(a) and math.isfinite(b) and b > a):
            raise ValueError(f"dropout ({a}, {b}, ...): need finite t_start < t_end")
        if edges is not None:
            edges = [(int(i), int(j)) for i, j in edges]
            for i, j in edges:
                if not (0 <= i < n and 0 <= j < n) or i == j:
                    raise ValueError(
                        f"dropout ({a}, {b}, ...): ({i}, {j}) is not an edge of vertices 0..{n - 1}"
                    )
        drops.append((float(a), float(b), edges))
    cuts = [x for a, b, _ in drops for x in (a, b) if 0.0 < x < s[-1]]
    g = np.unique(np.concatenate((s, cuts)))
    g = g[np.concatenate(([True], np.diff(g) > _time_tol(s)))]
    g[-1] = s[-1]
    mid = 0.5 * (g[:-1] + g[1:])
    newL = L[np.clip(np.searchsorted(s, mid, side="right") - 1, 0, len(dt) - 1)].copy()
    for a, b, edges in drops:
        hit = (mid > a) & (mid < b)
        if edges is None:
            newL[hit] = 0.0
            continue
        for i, j in edges:
            w = -newL[hit, i, j]
            newL[hit, i, j] = newL[hit, j, i] = 0.0
            newL[hit, i, i] -= w
            newL[hit, j, j] -= w
    return Schedule(newL, np.diff(g))


def flown_schedule(mission: Mission) -> Schedule:
    """The communication schedule of a mission's [network] (Sec. 2.2.3), as flown.

    A periodic schedule without dropouts stays one period (``periodic``); with dropouts it is
    written out over the simulated time, the dropouts applied, and it is no longer periodic.
    Random schedules cover the simulated time (and at least 2T); after its end a schedule holds
    its last graph.
    """
    net = mission.network
    if net is None:
        raise MissionError(f"{mission.file}: [network] is needed to fly or certify coordination")
    n = mission.n
    graphs = [laplacian(n, edges) for edges in net.topologies]
    s = net.schedule
    t_sim = mission.simulation.t_final if mission.simulation is not None else 0.0
    horizon = max(t_sim, 2.0 * net.T)
    if s.kind == "periodic":
        seq = s.sequence if s.sequence is not None else tuple(range(len(graphs)))
        sched = periodic_schedule([graphs[k] for k in seq], s.dwell)
        if net.dropouts:
            sched = repeat(sched, math.ceil(horizon / sched.duration))
    elif s.kind == "random":
        sched = random_schedule(graphs, s.period, horizon, s.seed, rule=s.rule)
    else:
        sched = schedule_from_log(s.file, n)
        if sched.duration < net.T:
            raise MissionError(
                f"{mission.file}: network.schedule.file = {s.file}: the log covers "
                f"{sched.duration:g} s, shorter than the PE window network.T = {net.T:g} s"
            )
    if net.dropouts:
        sched = with_dropouts(
            sched, [(d.start, d.stop, incident_edges(n, d.vehicles)) for d in net.dropouts]
        )
    return sched


# --------------------------------------------------------------------------------------------
# PE level (2.14), QoS estimate (4.29), window scan (Remark 10)
# --------------------------------------------------------------------------------------------


def pe_mu(
    L: ArrayLike, dt: ArrayLike, T: float, periodic: bool = True, Q: ArrayLike | None = None
) -> float:
    """Exact mu of the PE-like condition (2.14) for window T.

    mu = min over every window start t of lambda_min((1/n)(1/T) int_t^{t+T} Q L Q^T dtau).
    With ``periodic`` the schedule repeats forever (windows may wrap, T may exceed a period)
    and t ranges over one period; otherwise t ranges over [0, duration - T].

    Exactness: the window integral is affine in t between the instants where t or t + T
    crosses a switching instant, and lambda_min is concave on affine matrix families, so the
    minimum is attained at such an instant; exactly those candidates are evaluated (prefix
    sums of dt_k Q L_k Q^T, batched lowest-eigenvalue solves).  The value does not depend on Q.
    """
    return pe_mu_argmin(L, dt, T, periodic=periodic, Q=Q)[0]


def pe_mu_argmin(
    L: ArrayLike, dt: ArrayLike, T: float, periodic: bool = True, Q: ArrayLike | None = None
) -> tuple[float, float]:
    """``(mu, t_min)``: the exact mu of (2.14) (see :func:`pe_mu`) and a window start attaining it.

    ``t_min`` lies in [0, duration) when ``periodic``, in [0, duration - T] otherwise; the worst
    window is [t_min, t_min + T].
    """
    L, dt, n = _schedule_arrays(L, dt)
    T = _check_T(T)
    s = _switch_times(dt)
    P = s[-1]
    m = dt.shape[0]
    tol = _time_tol(s)
    # Candidate windows: start at a switching instant s_k (kind A, other end s_k + T) or end
    # at one (kind B, other end s_k - T); the window integral is W = sign (G(other) - F[k]).
    if periodic:
        kA = kB = np.arange(m)
        start = np.concatenate((s[:m], np.mod(s[:m] - T, P)))
        start[start >= P - tol] = 0.0
    else:
        if T > P + tol:
            raise ValueError(
                f"T = {T} s exceeds the schedule duration {P} s; no window fits (periodic=False)"
            )
        T = min(T, P)
        kA = np.nonzero(s + T <= P + tol)[0]
        kB = np.nonzero(s - T >= -tol)[0]
        start = np.clip(np.concatenate((s[kA], s[kB] - T)), 0.0, P - T)
    k = np.concatenate((kA, kB))
    sign = np.concatenate((np.ones(kA.size), -np.ones(kB.size)))
    # The same window found as kind A and kind B (T a sum of dwell times) is evaluated once.
    order = np.argsort(start, kind="stable")
    keep = order[np.concatenate(([True], np.diff(start[order]) > tol))]
    k, start, sign = k[keep], start[keep], sign[keep]
    F = _prefix(L, dt, None if Q is None else projection_or_default(n, Q))
    lam, i = _min_anchored_lambda(F, s, k, s[k] + sign * T, sign, periodic, Q is None)
    return lam / (n * T), float(start[i])


def window_mu(
    L: ArrayLike,
    dt: ArrayLike,
    T: float,
    starts: ArrayLike,
    periodic: bool = True,
    Q: ArrayLike | None = None,
) -> Array:
    """lambda_min((1/n)(1/T) int_t^{t+T} Q L Q^T dtau) for each window start t in ``starts``.

    The minimum of this over all t is mu of (2.14); over a grid it is only a sampled value
    (an upper bound on mu, not a certificate).
    """
    L, dt, n = _schedule_arrays(L, dt)
    T = _check_T(T)
    s = _switch_times(dt)
    t = np.asarray(starts, dtype=float)
    if t.ndim > 1 or not np.all(np.isfinite(t)):
        raise ValueError("starts must be a 1-D array of finite window start times")
    if not periodic and (np.any(t < -_time_tol(s)) or np.any(t + T > s[-1] + _time_tol(s))):
        raise ValueError(
            f"with periodic=False every window [t, t + T] must lie in [0, {s[-1]}] (T = {T})"
        )
    Q = None if Q is None else projection_or_default(n, Q)
    return _window_lambda_min(L, dt, s, T, np.atleast_1d(t), periodic, Q)


def qos_estimate(
    L: ArrayLike,
    dt: ArrayLike,
    T: float,
    t_grid: ArrayLike,
    periodic: bool = True,
    Q: ArrayLike | None = None,
) -> Array:
    """QoS estimate mu_hat(t) of (4.29) at the times ``t_grid`` (t >= T).

    mu_hat(t) = lambda_min((1/n)(1/T) int_{t-T}^t Q L Q^T dtau), the trailing-window level the
    thesis plots in Section 4.4 (n = 3 there, hence its 1/3).  Its minimum over all t >= T is
    mu of (2.14); over a finite grid it is an upper bound on mu.  With ``periodic=False`` the
    grid must lie in [T, duration].
    """
    t = np.atleast_1d(np.asarray(t_grid, dtype=float))
    T = _check_T(T)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError("t_grid must be a 1-D array of finite times")
    if np.any(t < T - 1e-12 * max(1.0, T)):
        raise ValueError(f"(4.29) is defined for t >= T = {T}; t_grid starts at {t.min()}")
    return window_mu(L, dt, T, np.maximum(t - T, 0.0), periodic=periodic, Q=Q)


@dataclass(frozen=True)
class WindowScan:
    """mu(T) of (2.14) over a set of windows and the rates of Remark 10 they guarantee.

    ``rate`` = mu/(4T), the factor of Remark 10's lambda*_cd that depends on the network;
    ``lambda_cd_star`` = mu/(4T) (1 + rho_k n/n_leaders)^{-1} (None without ``n_leaders``);
    ``k_P`` = 1/(nT), the gain attaining it; ``t_min`` the worst window start for each T.
    """

    T: Array
    mu: Array
    t_min: Array
    rate: Array
    k_P: Array
    lambda_cd_star: Array | None
    n: int

    @property
    def best(self) -> int:
        """Index of the T maximizing the guaranteed rate mu/(4T) (first one on ties)."""
        return int(np.argmax(self.rate))

    @property
    def T_best(self) -> float:
        return float(self.T[self.best])

    @property
    def mu_best(self) -> float:
        return float(self.mu[self.best])

    @property
    def rate_best(self) -> float:
        return float(self.rate[self.best])

    @property
    def k_P_best(self) -> float:
        return float(self.k_P[self.best])


def scan_window(
    L: ArrayLike,
    dt: ArrayLike,
    T_values: ArrayLike,
    periodic: bool = True,
    n_leaders: int | None = None,
    rho_k: float = 2.0,
    Q: ArrayLike | None = None,
) -> WindowScan:
    """Exact mu(T) of (2.14) for each T in ``T_values`` and the rate of Remark 10 it guarantees.

    Remark 10: with k_P = 1/(nT), Lemma 3's rate (4.9) is largest, lambda*_cd =
    mu/(4T) (1 + rho_k n/n_leaders)^{-1}, rho_k >= 2; with n_leaders = n (no integral states,
    the proportional-only system (C.13)) it is mu/(4T).  The (mu, T) pair to certify with is the
    one maximizing mu/(4T) (the leader factor does not depend on T); :attr:`WindowScan.best`.
    The maximum is over the given T values only.
    """
    Ls, dts, n = _schedule_arrays(L, dt)
    Ts = np.atleast_1d(np.asarray(T_values, dtype=float))
    if Ts.ndim != 1 or Ts.size == 0:
        raise ValueError("T_values must be a non-empty 1-D array of windows in s")
    if n_leaders is not None and not (int(n_leaders) == n_leaders and 1 <= n_leaders <= n):
        raise ValueError(f"n_leaders must be an integer in 1..{n}, got {n_leaders!r}")
    if not (math.isfinite(rho_k) and rho_k >= 2.0):
        raise ValueError(f"rho_k must be >= 2 (Lemma 3, Eq. (4.9)), got {rho_k!r}")
    res = [pe_mu_argmin(Ls, dts, float(T), periodic=periodic, Q=Q) for T in Ts]
    mu = np.array([r[0] for r in res])
    rate = mu / (4.0 * Ts)
    if n_leaders is None:
        star = None
    else:
        star = rate if n_leaders == n else rate / (1.0 + rho_k * n / n_leaders)
    return WindowScan(
        T=Ts,
        mu=mu,
        t_min=np.array([r[1] for r in res]),
        rate=rate,
        k_P=1.0 / (n * Ts),
        lambda_cd_star=star,
        n=n,
    )


# --------------------------------------------------------------------------------------------
# Internals
# --------------------------------------------------------------------------------------------


def _square_stack(A: ArrayLike, name: str) -> Array:
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f"{name} must be square matrices of shape (..., n, n), got {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name} has non-finite entries")
    return A


def _validate_laplacians(L: Array, name: str) -> None:
    scale = max(1.0, float(np.max(np.abs(L)))) if L.size else 1.0
    tol = 1e-9 * scale
    step = max(1, _BYTES_PER_BATCH // (8 * L.shape[-1] ** 2))
    flat = L.reshape(-1, *L.shape[-2:])
    for a in range(0, flat.shape[0], step):
        blk = flat[a : a + step]
        if np.max(np.abs(blk - np.swapaxes(blk, -1, -2)), initial=0.0) > tol:
            raise ValueError(f"{name} must be symmetric Laplacians of undirected graphs")
    if np.max(np.abs(L.sum(axis=-1)), initial=0.0) > tol * L.shape[-1]:
        raise ValueError(f"{name} must be Laplacians: every row must sum to zero (L 1 = 0)")


def _schedule_arrays(
    L: ArrayLike, dt: ArrayLike, keep_zero: bool = False
) -> tuple[Array, Array, int]:
    """Validated (L, dt, n); dwell intervals of zero length are dropped unless ``keep_zero``."""
    L = _square_stack(L, "L")
    if L.ndim != 3:
        raise ValueError(f"L must be a stack of Laplacians of shape (m, n, n), got {L.shape}")
    m, n = L.shape[0], L.shape[-1]
    if n < 2:
        raise ValueError(f"L must describe n >= 2 vehicles, got n = {n}")
    dt = np.asarray(dt, dtype=float)
    if dt.shape != (m,):
        raise ValueError(f"dt must have shape ({m},) to match L, got {dt.shape}")
    if not np.all(np.isfinite(dt)) or np.any(dt < 0):
        raise ValueError("dt must hold finite, non-negative dwell times in s")
    if not dt.sum() > 0:
        raise ValueError("dt must have a positive total duration")
    _validate_laplacians(L, "L")
    if not keep_zero and np.any(dt == 0):
        keep = dt > 0
        L, dt = L[keep], dt[keep]
    return L, dt, n


def _check_T(T: float) -> float:
    if not (isinstance(T, int | float | np.floating | np.integer) and math.isfinite(T) and T > 0):
        raise ValueError(f"T must be a positive window length in s, got {T!r}")
    return float(T)


def _switch_times(dt: Array) -> Array:
    return np.concatenate(([0.0], np.cumsum(dt)))


def _time_tol(s: Array) -> float:
    return 1e-12 * max(1.0, float(s[-1]))


def _time_in_intervals(s: Array, t: float, periodic: bool) -> Array:
    """Time spent in each dwell interval during [0, t] (the schedule repeated if periodic)."""
    P = s[-1]
    q = math.floor(t / P) if periodic else 0
    r = t - q * P
    return q * np.diff(s) + np.clip(r - s[:-1], 0.0, np.diff(s))


def _prefix(L: Array, dt: Array, Q: Array | None) -> Array:
    """F[k] = sum_{j<k} dt_j Q L_j Q^T, shape (m + 1, n - 1, n - 1), built in batches.

    Without Q, F[k] = sum_{j<k} dt_j L_j (m + 1, n, n); window integrals are then deflated by
    :func:`_deflate`, which gives them the spectrum of Q W Q^T (plus one eigenvalue above it).
    """
    m, n = L.shape[0], L.shape[-1]
    r = n if Q is None else Q.shape[0]
    F = np.empty((m + 1, r, r))
    F[0] = 0.0
    step = max(1, _BYTES_PER_BATCH // (8 * n * n))
    for a in range(0, m, step):
        b = min(m, a + step)
        block = L[a:b] * dt[a:b, None, None]
        if Q is not None:
            block = Q @ block @ Q.T
            block += np.swapaxes(block, -1, -2)
            block *= 0.5
        np.cumsum(block, axis=0, out=F[a + 1 : b + 1])
        F[a + 1 : b + 1] += F[a]
    return F


def _deflate(W: Array) -> Array:
    """W + (c/n) 1 1^T in place, c = |trace W|, for window integrals W of Laplacians (W 1 = 0).

    Its eigenvalues are those of Q W Q^T and c >= lambda_min(Q W Q^T) (Section 4.1.1: the
    spectrum of Q W Q^T is that of W without the eigenvalue 0 of 1_n), so both have the same
    lambda_min.  A stack of diagonals (b, n) is deflated the same way.
    """
    n = W.shape[-1]
    if W.ndim == 2:
        W += (np.abs(W.sum(axis=1)) / n)[:, None]
    else:
        W += (np.abs(np.trace(W, axis1=1, axis2=2)) / n)[:, None, None]
    return W


def _integral_to(F: Array, s: Array, t: Array, periodic: bool) -> Array:
    """G(t) = int_0^t Q L Q^T for each t: F interpolated linearly inside each dwell interval,
    extended by G(t + P) = G(t) + F[m] when periodic (P = s[-1]), clipped to [0, P] otherwise."""
    P = s[-1]
    m = F.shape[0] - 1
    if periodic:
        q = np.floor(t / P)
        u = t - q * P
    else:
        q = None
        u = np.clip(t, 0.0, P)
    k = np.clip(np.searchsorted(s, u, side="right") - 1, 0, m - 1)
    w = np.clip((u - s[k]) / (s[k + 1] - s[k]), 0.0, 1.0)
    shape = (-1,) + (1,) * (F.ndim - 1)
    out: Array = F[k + 1] - F[k]
    out *= w.reshape(shape)
    out += F[k]
    if q is not None:
        out += q.reshape(shape) * F[m]
    return out


def _lambda_min(W: Array) -> Array:
    """Smallest eigenvalue of each symmetric matrix in the stack W (b, r, r)."""
    if W.shape[-1] < 16:
        return np.linalg.eigvalsh(W)[:, 0].astype(np.float64, copy=False)
    # LAPACK dsyevr for the lowest eigenvalue only: about twice as fast as a full eigvalsh.
    out = np.empty(W.shape[0])
    for i in range(W.shape[0]):
        w, _, _, _, info = _dsyevr(W[i], compute_v=0, range="I", il=1, iu=1)
        out[i] = w[0] if info == 0 else np.linalg.eigvalsh(W[i])[0]
    return out


def _batch_size(r: int) -> int:
    return max(1, _BYTES_PER_BATCH // (4 * 8 * r * r))


def _anchored_windows(
    F: Array, s: Array, k: IntArray, other: Array, sign: Array, periodic: bool, deflate: bool
) -> Array:
    """Unnormalized window integrals W = sign (G(other) - F[k]) for the given candidates."""
    W = _integral_to(F, s, other, periodic)
    W -= F[k]
    W *= sign.reshape((-1,) + (1,) * (F.ndim - 1))
    return _deflate(W) if deflate else W


def _min_anchored_lambda(
    F: Array, s: Array, k: IntArray, other: Array, sign: Array, periodic: bool, deflate: bool
) -> tuple[float, int]:
    """min over candidates of lambda_min(W_c), W_c = sign_c (G(other_c) - F[k_c]), and its index.

    Large matrices are screened: the windows with the smallest diagonal entry (an upper bound
    on lambda_min) are solved first, and a later window is solved only when W_c - mu* I (mu*
    the running minimum, lowered by 1e-12 ||W||) has no Cholesky factor, i.e. when it can
    still lower mu*.  The result is the minimum to rounding level.
    """
    r, c = F.shape[-1], k.shape[0]
    step = _batch_size(r)
    if r < 16:
        parts = []
        for a in range(0, c, step):
            sl = slice(a, a + step)
            W = _anchored_windows(F, s, k[sl], other[sl], sign[sl], periodic, deflate)
            parts.append(_lambda_min(W))
        lam = np.concatenate(parts)
        i = int(np.argmin(lam))
        return float(lam[i]), i
    Fd = np.ascontiguousarray(np.diagonal(F, axis1=1, axis2=2))
    order = np.argsort(_anchored_windows(Fd, s, k, other, sign, periodic, deflate).min(axis=1))
    head = order[:64]
    lam = _lambda_min(_anchored_windows(F, s, k[head], other[head], sign[head], periodic, deflate))
    best, best_i = float(lam.min()), int(head[np.argmin(lam)])
    eye = np.eye(r)
    for a in range(64, c, step):
        idx = order[a : a + step]
        W = _anchored_windows(F, s, k[idx], other[idx], sign[idx], periodic, deflate)
        shift = 1e-12 * max(1.0, float(np.max(np.abs(W))))
        for j in range(idx.shape[0]):
            A = W[j] - (best - shift) * eye
            if _dpotrf(A, lower=1, clean=0)[1] == 0:
                continue  # W_j - (mu* - shift) I > 0: this window cannot lower mu*
            lam_j = float(_lambda_min(W[j : j + 1])[0])
            if lam_j < best:
                best, best_i = lam_j, int(idx[j])
    return best, best_i


def _window_lambda_min(
    L: Array, dt: Array, s: Array, T: float, starts: Array, periodic: bool, Q: Array | None
) -> Array:
    n = L.shape[-1]
    F = _prefix(L, dt, Q)
    out = np.empty(starts.shape[0])
    for a in range(0, starts.shape[0], step := _batch_size(F.shape[-1])):
        t = starts[a : a + step]
        W = _integral_to(F, s, t + T, periodic)
        W -= _integral_to(F, s, t, periodic)
        out[a : a + step] = _lambda_min(_deflate(W) if Q is None else W)
    return out / (n * T)
