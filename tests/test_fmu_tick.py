"""The isolated worker's compiled tick (analysis.fmu.tick) against a model made of Python
callbacks with the FMI 2.0 and 3.0 signatures: calls in order with the right arguments, the
shared page's function code and per-instance start time, and where it stops."""

from __future__ import annotations

import ctypes as ct
import struct
import time

import pytest

from analysis.fmu.tick import CONTEXT, FAILED, FLAGGED, GROUP, compile_tick

CODES = {"SetReal": 5, "GetReal": 7, "DoStep": 8}
SLOT, DATA = 4, 64
COUNT, N_IN, N_OUT = 3, 2, 3


class Model:
    """COUNT instances: y = (u0 + u1, t, dt) after each step; ``fail`` = (instance,
    function, status) makes that call return that status; ``flags`` (instance, terminate,
    early, last) sets the FMI 3.0 doStep outputs."""

    def __init__(self, fmi3: bool, fail=None, flags=None) -> None:
        self.fmi3, self.fail, self.flags = fmi3, fail, flags
        self.calls: list[tuple] = []
        self.page = (ct.c_uint8 * (DATA + 8 * 2))()
        self.stamps: list[tuple[int, int, float]] = []
        self.components = [ct.c_int(k) for k in range(COUNT)]
        extra = [ct.c_size_t] if fmi3 else []
        array = ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.POINTER(ct.c_uint32), ct.c_size_t,
                             ct.POINTER(ct.c_double), *extra)  # fmt: skip
        if fmi3:
            b = ct.POINTER(ct.c_bool)
            step = ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.c_double, ct.c_double, ct.c_bool,
                                b, b, b, ct.POINTER(ct.c_double))  # fmt: skip
        else:
            step = ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.c_double, ct.c_double, ct.c_int)
        self.set, self.get = array(self._set), array(self._get)
        self.step = step(self._step)
        self.u = {}

    def _k(self, c) -> int:
        return [ct.addressof(x) for x in self.components].index(c)

    def _status(self, k: int, function: str) -> int:
        code, page = self.page[0], self.page
        self.stamps.append((code, *struct.unpack_from("<id", bytes(page), SLOT)))
        assert code == CODES[function]
        if self.fail and self.fail[:2] == (k, function):
            return self.fail[2]
        return 1 if k == 1 else 0  # Warning is no failure

    def _set(self, c, vr, n, values, *nv):
        k = self._k(c)
        assert (n, [vr[0], vr[1]], nv) == (N_IN, [10, 11], (N_IN,) if self.fmi3 else ())
        self.u[k] = (values[0], values[1])
        self.calls.append(("set", k))
        return self._status(k, "SetReal")

    def _step(self, c, t, dt, no_set_prior, *outs):
        k = self._k(c)
        assert bool(no_set_prior)
        self.t = (t, dt)
        self.calls.append(("step", k))
        if self.fmi3 and self.flags and self.flags[0] == k:
            outs[1][0], outs[2][0], outs[3][0] = self.flags[1:]
        return self._status(k, "DoStep")

    def _get(self, c, vr, n, values, *nv):
        k = self._k(c)
        assert (n, [vr[j] for j in range(3)]) == (N_OUT, [20, 21, 22])
        values[0], values[1], values[2] = sum(self.u[k]), *self.t
        self.calls.append(("get", k))
        return self._status(k, "GetReal")

    def run(self, t: float, dt: float):
        tick = compile_tick(self.fmi3, 1, 1, SLOT, DATA)
        struct.pack_into("<dd", self.page, DATA, t, dt)
        comps = (ct.c_int64 * COUNT)(*(ct.addressof(x) for x in self.components))
        inputs = (ct.c_double * (COUNT * N_IN))(*range(1, COUNT * N_IN + 1))
        outputs = (ct.c_double * (COUNT * N_OUT))()
        result, flags = (ct.c_int32 * 3)(), (ct.c_uint8 * 16)()
        vr_in, vr_out = (ct.c_uint32 * 2)(10, 11), (ct.c_uint32 * 3)(20, 21, 22)

        def at(x) -> int:
            return ct.cast(x, ct.c_void_p).value

        fields = {"count": COUNT, "do_step": at(self.step), "do_step_code": CODES["DoStep"],
                  "components": at(comps), "page": at(self.page),
                  "clock_gettime": at(ct.CDLL(None).clock_gettime), "result": at(result),
                  "flags": at(flags)}  # fmt: skip
        set_call = {"function": at(self.set), "value_references": at(vr_in), "n_references": 2,
                    "values": at(inputs), "stride": 8 * N_IN, "n_values": N_IN,
                    "code": CODES["SetReal"]}  # fmt: skip
        get_call = {"function": at(self.get), "value_references": at(vr_out), "n_references": 3,
                    "values": at(outputs), "stride": 8 * N_OUT, "n_values": N_OUT,
                    "code": CODES["GetReal"]}  # fmt: skip
        words = [fields[n] for n in CONTEXT] + [set_call[n] for n in GROUP]
        words += [get_call[n] for n in GROUP]
        context = (ct.c_int64 * len(words))(*words)
        before = time.monotonic()
        code = tick(context)
        self.before, self.after = before, time.monotonic()
        return code, list(outputs), tuple(result), bytes(flags)


@pytest.mark.parametrize("fmi3", [False, True])
def test_the_tick_steps_every_instance_in_order(fmi3):
    m = Model(fmi3)
    code, y, _, _ = m.run(2.5, 0.01)
    assert code == 0
    assert m.calls == [(c, k) for k in range(COUNT) for c in ("set", "step", "get")]
    assert m.u == {0: (1.0, 2.0), 1: (3.0, 4.0), 2: (5.0, 6.0)}  # instance k's own row
    assert y == [3.0, 2.5, 0.01, 7.0, 2.5, 0.01, 11.0, 2.5, 0.01]
    # before each call: its code; before each instance's work: its index and start time
    assert [s[1] for s in m.stamps] == [k for k in range(COUNT) for _ in range(3)]
    began = [s[2] for s in m.stamps]
    assert all(m.before <= b <= m.after for b in began)
    assert began[0] == began[2] and began[2] <= began[3]


@pytest.mark.parametrize("fmi3", [False, True])
@pytest.mark.parametrize("function", ["SetReal", "DoStep", "GetReal"])
def test_the_tick_stops_at_the_first_status_worse_than_warning(fmi3, function):
    m = Model(fmi3, fail=(1, function, 3))
    code, _, result, _ = m.run(0.0, 0.1)
    assert code == FAILED and result == (1, CODES[function], 3)
    stop = {"SetReal": 0, "DoStep": 1, "GetReal": 2}[function]
    assert m.calls == [(c, 0) for c in ("set", "step", "get")] + [
        (c, 1) for c in ("set", "step", "get")[: stop + 1]
    ]


@pytest.mark.parametrize(("terminate", "early"), [(True, False), (False, True)])
def test_an_fmi3_step_that_asks_to_terminate_or_returns_early_stops_the_tick(terminate, early):
    m = Model(True, flags=(2, terminate, early, 0.125))
    code, _, result, flags = m.run(0.0, 0.25)
    assert code == FLAGGED and result[0] == 2
    assert (bool(flags[1]), bool(flags[2])) == (terminate, early)
    assert struct.unpack_from("<d", flags, 8)[0] == 0.125
    assert m.calls[-1] == ("step", 2)  # no fmi3GetFloat64 after it
