"""The master's communication step as straight-line Python, generated once per run from its plan.

A step of the Trajectory -> Imu -> Ins system is seven FMI calls (three fmi2DoStep, two
fmi2GetReal, two fmi2SetReal) plus a gather copy. Walking the plan's nested tuples for every
step (loops, unpacking, attribute look-ups) cost ~5 us per step here, a fifth of the FMI-call
floor. ``compile_steps`` writes the same calls, in the same order with the same arguments, as
the body of one loop whose constants are closure cells, and compiles it.

The generated function is ``steps(k0, k1, watch, seen) -> k``: it runs steps k0 .. k1 - 1 at
``t = t0 + k * h`` (never accumulated) and returns the next step number: k1, or earlier, right
after a step in which the log counter ``count[0]`` moved away from ``seen`` while ``watch`` is
true (the caller then looks at the events). A call returning a status above fmi2Warning, or
raising, raises ``failed(exc, component, t)`` (an exception class) for the failing component
(None if the exception did not come from a status) at the step's start time; the steps before
it are complete.
"""

from __future__ import annotations

import ctypes


def _call(lines: list, fn: str, args: str, function: str, comp: str, indent: str) -> None:
    lines.append(f"{indent}s = {fn}({args})")
    lines.append(f"{indent}if s > 1:")
    lines.append(f"{indent}    raise failed(FMICallException({function!r}, s), {comp!r}, t)")


def compile_steps(plan, t0: float, h: float, count, failed):
    """``steps(k0, k1, watch, seen)`` for ``plan`` (master.build_transfers' structure)."""
    from fmpy.fmi1 import FMICallException

    consts: dict = {"t0": float(t0), "h": float(h), "count": count, "failed": failed,
                    "FMICallException": FMICallException, "memmove": ctypes.memmove}

    def const(value, prefix: str) -> str:
        name = f"{prefix}{len(consts)}"
        consts[name] = value
        return name

    def get_set_args(c_, vrs_, n_, buf_) -> str:
        return f"{const(c_, 'c')}, {const(vrs_, 'v')}, {n_}, {const(buf_, 'b')}"

    body: list = []
    ind = " " * 12
    for name, do_step, c, transfers, merged in plan:
        for set_, c0, vrs0, m0, buf0, copies, set_name in merged:
            for dst, src, nbytes in copies:
                body.append(f"{ind}memmove({dst}, {src}, {nbytes})")
            _call(body, const(set_, "f"), get_set_args(c0, vrs0, m0, buf0), set_name, name, ind)
        _call(body, const(do_step, "f"), f"{const(c, 'c')}, t, h, 1", "fmi2DoStep", name, ind)
        for get, c1, vrs, n, buf, sets, get_name, _ in transfers:
            _call(body, const(get, "f"), get_set_args(c1, vrs, n, buf), get_name, name, ind)
            for set_, c2, vrs2, m, view, dest, set_name in sets:
                _call(body, const(set_, "f"), get_set_args(c2, vrs2, m, view), set_name, dest, ind)
    names = list(consts)
    src = [f"def make({', '.join(names)}):",
           "    def steps(k0, k1, watch, seen):",
           "        t = t0 + k0 * h",
           "        try:",
           "          for k in range(k0, k1):",
           "            t = t0 + k * h",
           *body,
           "            if watch and count[0] != seen:",
           "                return k + 1",
           "        except failed:",
           "            raise",
           "        except Exception as e:",
           "            raise failed(e, None, t) from None",
           "        return k1",
           "    return steps"]
    namespace: dict = {}
    exec(compile("\n".join(src), "<master steps>", "exec"), namespace)  # noqa: S102 (our own source)
    steps = namespace["make"](*(consts[n] for n in names))
    steps.source = "\n".join(src)
    return steps
