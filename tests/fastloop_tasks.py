"""Child-process tasks for ``tests/test_fastloop.py``: whole runs with the C loop of
``cosim.fastloop`` or (``COSIM_FASTLOOP=0`` in the child's environment) the Python loop
of ``cosim.algorithm``. Plain values out; imports neither ``models`` nor ``fmus``."""
from __future__ import annotations

import warnings
from pathlib import Path


def _watch():
    """Record whether each run's algorithm got the C loop."""
    import cosim.algorithm as algorithm

    seen = []
    original = algorithm.FixedStepAlgorithm.initialize

    def initialize(self, *args, **kwargs):
        original(self, *args, **kwargs)
        seen.append(self.executor.kind == "C")
    algorithm.FixedStepAlgorithm.initialize = initialize
    return seen


def _columns(res):
    return {n: [float(x) for x in res.data[n]] for n in res.data.dtype.names}


def examples(runs, algorithm="gauss-seidel"):
    """Example systems, ``[(ssd, stop)]``, in one process: the recorded columns of
    each, and whether the C loop ran every one of them."""
    import cosim

    seen, columns = _watch(), {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for ssd, stop in runs:
            columns[Path(ssd).stem] = _columns(cosim.simulate(ssd, stop=stop,
                                                              algorithm=algorithm))
    return {"compiled": seen == [True] * len(runs), "columns": columns}


def blocks(fmu, algorithm="gauss-seidel", stop=0.013, step=0.001, fail_at=None,
           fail_get_at=None, csv=None, transform=None):
    """Test blocks at three rates, Real, Integer and Boolean outputs recorded:
    ``src`` (rate 1) ramps into ``gain`` (rate 2: every other base step, 2 ms) and into
    ``fine`` (rate 1/2: two 0.5 ms sub-steps per base step), ``gain.y`` into ``integ``
    (through ``transform = (factor, offset)``, an SSP LinearTransformation, if given).
    Returns the columns, or the error, and whether the C loop ran."""
    import cosim
    from cosim.errors import CosimError
    from cosim.system import System

    s = System("blocks")
    s.add_component("src", fmu, parameters={"slope": 2.0, "ramp0": -0.01})
    gain = {"a": 3.0, "b": 0.5}
    if fail_get_at is not None:
        gain["fail_get_at"] = fail_get_at
    s.add_component("gain", fmu, parameters=gain, rate=2)
    s.add_component("fine", fmu, parameters={"a": -1.0}, rate="1/2")
    integ = {} if fail_at is None else {"fail_at": fail_at}
    s.add_component("integ", fmu, parameters=integ)
    s.connect("src.ramp", "gain.u")
    s.connect("src.ramp", "fine.u")
    factor, offset = transform or (None, None)
    s.connect("gain.y", "integ.u", factor=factor, offset=offset)
    record = ["src.ramp", "integ.u", "gain.y", "gain.positive", "gain.n_steps", "fine.y", "fine.x",
              "fine.n_steps", "integ.x", "integ.last_h", "integ.positive"]
    seen = _watch()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = cosim.simulate(s, stop=stop, step=step, algorithm=algorithm,
                                 record=record, out=csv)
    except CosimError as exc:
        return {"compiled": seen == [True], "error": f"{type(exc).__name__}: {exc}",
                "csv": Path(csv).read_text() if csv else None}
    return {"compiled": seen == [True], "columns": _columns(res)}


def observers_see_every_sample(fmu, stop=0.6, step=0.001):
    """A run of more than two blocks of samples: what a duck-typed observer (observe()
    only) and an Observer subclass with its own observe() saw, and the recorder's."""
    import cosim
    from cosim.observers import Observer
    from cosim.system import System

    class Duck:
        def __init__(self):
            self.times = []

        def start(self, columns, units, meta):
            pass

        def observe(self, t, values):
            self.times.append(float(t))
            assert len(values) == 1

        def finish(self, error):
            self.error = error

    class Sub(Observer):
        def __init__(self):
            self.times, self.x = [], []

        def observe(self, t, values):
            self.times.append(t)
            self.x.append(float(values[0]))

    s = System("one")
    s.add_component("src", fmu, parameters={"slope": 2.0})
    duck, sub = Duck(), Sub()
    seen = _watch()
    res = cosim.simulate(s, stop=stop, step=step, record=["src.ramp"], observers=[duck, sub])
    return {"compiled": seen == [True], "duck": duck.times, "sub": sub.times,
            "sub_x": sub.x, "time": [float(t) for t in res.data["time"]],
            "ramp": [float(x) for x in res.data["src.ramp"]], "error": duck.error}


def loaded_library():
    """Where the C loop was loaded from (None: not loaded)."""
    from cosim import fastloop

    lib = fastloop.library()
    return None if lib is None else lib._name
