"""Time per state of ``D(q)``, ``c(q, dq)``, ``g(q)``: Pinocchio against the CasADi SX twin.

Methods: (a) Pinocchio called from Python (raw ``pin.crba``/``nonLinearEffects``/
``computeGeneralizedGravity`` and through ``Robot``), (b) the SX ``Function`` called from Python
per state, (c) the same ``Function.map`` over N states in one call, (d) compiled (CasADi C code
generation + gcc, in a temporary folder), per state and mapped. Prints a Markdown table naming the
machine, and the largest relative difference to Pinocchio of every method.

    python benchmarks/bench_dynamics.py                # ur5 and panda, N = 1000
    python benchmarks/bench_dynamics.py --n 200 --no-compile
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from vpf_sym.robots import load, random_states

QUANTITIES = ("D", "c", "g")


def machine() -> str:
    """One line naming the machine and the library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{platform.node()}: {cpu}, {os.cpu_count()} logical cores, Python "
        f"{platform.python_version()}, CasADi {ca.__version__}, "  # type: ignore[attr-defined]
        f"Pinocchio {pin.__version__}"
    )


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """Best wall time [s] of ``repeats`` calls of ``fn``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _loop(f: Callable, args: Sequence[Any]) -> Callable[[], list]:
    """A call of ``f`` on every state in turn (what a Python simulation loop pays)."""
    return lambda: [f(*a) for a in zip(*args, strict=True)]


def _once(f: Callable, args: Sequence[Any]) -> Callable[[], object]:
    """One call of ``f`` on the stacked states (a mapped Function)."""
    return lambda: f(*args)


def _row(method: str, calls: Mapping[str, Callable[[], object]], repeats: int, n: int,
         err: float) -> dict:
    us = 1e6 / n
    return {"method": method, "err": err, **{k: best_time(calls[k], repeats) * us
                                             for k in QUANTITIES}}


def _stack(out, n: int, nq: int, matrix: bool) -> np.ndarray:
    a = np.asarray(out.full() if hasattr(out, "full") else out, dtype=float)
    return a.reshape(nq, n, nq).transpose(1, 0, 2) if matrix else a.T


def generate_c(functions: dict[str, ca.Function], folder: Path, name: str = "dyn") -> Path:
    """Write the C source of ``functions`` into ``folder``; return the path of the .c file."""
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for f in functions.values():
        gen.add(f)
    gen.generate(f"{folder}{os.sep}")
    return folder / f"{name}.c"


def compile_c(source: Path, functions: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """Compile ``source`` with gcc -O2 into a shared library and load its functions."""
    lib = source.with_suffix(".so")
    subprocess.run(
        ["gcc", "-O2", "-fPIC", "-shared", str(source), "-o", str(lib)],
        check=True,
        capture_output=True,
    )
    return {k: ca.external(f.name(), str(lib)) for k, f in functions.items()}


def bench_robot(name: str, n: int, repeats: int, compiled: bool) -> list[dict]:
    """Rows ``{"robot", "method", "D", "c", "g", "err"}``: time per state [us], max rel. error."""
    robot = load(name)
    sym = robot.symbolic()
    Q, dQ = random_states(robot, n, 0)
    QP = [robot.to_pinocchio(q) for q in Q]
    model, data = robot.model, robot.model.createData()
    model0 = pin.Model(model)
    model0.gravity = pin.Motion.Zero()
    data0 = model0.createData()
    ref = {
        "D": np.array([robot.D(q) for q in Q]),
        "c": np.array([robot.c(q, v) for q, v in zip(Q, dQ, strict=True)]),
        "g": np.array([robot.g(q) for q in Q]),
    }

    def err(values: dict[str, np.ndarray]) -> float:
        e = 0.0
        for k in QUANTITIES:
            diff = np.linalg.norm((values[k] - ref[k]).reshape(n, -1), axis=1)
            scale = np.maximum(np.linalg.norm(ref[k].reshape(n, -1), axis=1), 1e-12)
            e = max(e, float(np.max(diff / scale)))
        return e

    args = {"D": [Q], "c": [Q, dQ], "g": [Q]}
    margs = {"D": [Q.T], "c": [Q.T, dQ.T], "g": [Q.T]}
    raw = {
        "D": _loop(lambda qp: pin.crba(model, data, qp), [QP]),
        "c": _loop(lambda qp, v: pin.nonLinearEffects(model0, data0, qp, v), [QP, dQ]),
        "g": _loop(lambda qp: pin.computeGeneralizedGravity(model, data, qp), [QP]),
    }
    wrapped = {k: _loop(getattr(robot, k), args[k]) for k in QUANTITIES}
    rows = [
        _row("(a) Pinocchio, raw pin calls", raw, repeats, n, 0.0),
        _row("(a') Pinocchio via Robot (checks, cos/sin map)", wrapped, repeats, n, 0.0),
    ]

    def per_state_values(funcs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return {k: np.array([np.asarray(v) for v in _loop(funcs[k], args[k])()]).reshape(
            ref[k].shape) for k in QUANTITIES}

    def mapped_values(funcs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        return {k: _stack(funcs[k](*margs[k]), n, robot.nq, k == "D") for k in QUANTITIES}

    sx = {"D": sym.D, "c": sym.c, "g": sym.g}
    rows.append(_row("(b) SX Function per state", {k: _loop(sx[k], args[k]) for k in sx},
                     repeats, n, err(per_state_values(sx))))
    maps = {k: f.map(n) for k, f in sx.items()}
    rows.append(_row(f"(c) SX Function.map({n})", {k: _once(maps[k], margs[k]) for k in maps},
                     repeats, n, err(mapped_values(maps))))

    if compiled and shutil.which("gcc"):
        folder = Path(tempfile.mkdtemp(prefix="vpf_bench_"))
        try:
            funcs = {**sx, **{f"{k}_map": f for k, f in maps.items()}}
            t0 = time.perf_counter()
            ext = compile_c(generate_c(funcs, folder, f"dyn_{name}"), funcs)
            t_build = time.perf_counter() - t0
            one = {k: ext[k] for k in QUANTITIES}
            many = {k: ext[f"{k}_map"] for k in QUANTITIES}
            rows.append(_row(f"(d) compiled per state (gcc -O2, build {t_build:.1f} s)",
                             {k: _loop(one[k], args[k]) for k in one}, repeats, n,
                             err(per_state_values(one))))
            rows.append(_row(f"(d) compiled map({n})", {k: _once(many[k], margs[k]) for k in many},
                             repeats, n, err(mapped_values(many))))
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    for r in rows:
        r["robot"] = f"{name} (nq={robot.nq})"
    return rows


def markdown(rows: list[dict], n: int) -> str:
    """Markdown table of the rows (times per state [us], ratio of D+c+g to raw Pinocchio)."""
    lines = [
        f"Time per state [us], best of repeats, N = {n} random states; machine: {machine()}",
        "",
        "| robot | method | D | c | g | D+c+g vs Pinocchio | max rel. err |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    base: dict[str, float] = {}
    for r in rows:
        total = r["D"] + r["c"] + r["g"]
        base.setdefault(r["robot"], total)
        lines.append(
            f"| {r['robot']} | {r['method']} | {r['D']:.3g} | {r['c']:.3g} | {r['g']:.3g} | "
            f"{total / base[r['robot']]:.2f}x | {r['err']:.1e} |"
        )
    return "\n".join(lines)


def run(robots: Sequence[str] = ("ur5", "panda"), n: int = 1000, repeats: int = 5,
        compiled: bool = True) -> list[dict]:
    """Benchmark every robot; return the table rows."""
    return [row for name in robots for row in bench_robot(name, n, repeats, compiled)]


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: print the Markdown table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", nargs="+", default=["ur5", "panda"])
    p.add_argument("--n", type=int, default=1000, help="number of random states")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--no-compile", action="store_true", help="skip (d), the gcc build")
    a = p.parse_args(argv)
    print(markdown(run(a.robots, a.n, a.repeats, not a.no_compile), a.n))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
