"""C code generation of the controller twin: ``vpf export`` (private; the public entry is
:func:`vpf_sym.control.symbolic.export_controller`).

Writes ``vpf_controller.c``/``.h`` (CasADi code generation of the SX twin ``u(q, dq)``,
library code, no ``main``), ``controller.json`` and ``README.md`` (scenario, gains, the C
signature). Controllers with N >= 5 table fields take the lean path of
:mod:`~vpf_sym.control._lean_export`: the tables go to ``vpf_controller_tables.bin``, loaded
by ``vpf_init(path)`` in the C code, instead of being embedded.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import casadi as ca

from vpf_sym.control import _lean_export as _lean
from vpf_sym.control._pointwise import is_pointwise
from vpf_sym.control._sx_nd_tables import gather_tables
from vpf_sym.control.controller import Controller, build_controller
from vpf_sym.control.symbolic import (
    C_PREFIX,
    FUNCTION_NAME,
    _controller_expr,
    _scalar_gains,
)


def _signature(n: int) -> str:
    return (f"int {C_PREFIX}{FUNCTION_NAME}(const casadi_real** arg, casadi_real** res, "
            f"casadi_int* iw, casadi_real* w, int mem)")


def _json_gains(gains: dict) -> dict:
    return {o: _scalar_gains(g) for o, g in gains.items()}


def export(scenario_or_ctrl, out_dir, *, gains: str | None = None,
           name: str | None = None) -> Path:
    """:func:`vpf_sym.control.symbolic.export_controller` (same arguments and result)."""
    scenario = None
    if isinstance(scenario_or_ctrl, Controller):
        ctrl = scenario_or_ctrl
    else:
        scenario = _scenario(scenario_or_ctrl, gains)
        from vpf_sym.scenario.check import check_scenario

        ctrl = build_controller(scenario, check_scenario(scenario))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator("vpf_controller.c", {"with_header": True, "prefix": C_PREFIX})
    with gather_tables() as sink:  # N >= 5 table lookups are recorded, not embedded
        q, dq, u = _controller_expr(ctrl)
    tables = None
    if not sink:
        cg.add(ca.Function(f"{C_PREFIX}{FUNCTION_NAME}", [q, dq], [u], ["q", "dq"], ["u"]))
        cg.generate(str(out) + "/")
    else:
        core, data, names = _lean.lean_core(q, dq, u, sink)
        cg.add(core)
        cg.generate(str(out) + "/")
        chk = _lean.write_tables(out / _lean.DATA_FILE, data)
        with open(out / "vpf_controller.c", "a") as fh:
            fh.write(_lean.c_wrapper([len(d) for d in data], chk))
        with open(out / "vpf_controller.h", "a") as fh:
            fh.write(_lean.HEADER)
        tables = {"file": _lean.DATA_FILE, "bytes": (out / _lean.DATA_FILE).stat().st_size,
                  "entries": [len(d) for d in data], "fields": names,
                  "checksum": f"{chk:#018x}", "init": "int vpf_init(const char* path)"}
    n = int(ctrl.robot.nq)  # type: ignore[attr-defined]
    meta = {
        "scenario": name or (scenario.name if scenario is not None else None),
        "robot": getattr(ctrl.robot, "name", None),
        "mode": ctrl.mode,
        "space": ctrl.space,
        "field_dim": ctrl.dim,
        "frame": None if ctrl.space == "joint" else (
            ctrl.frame or getattr(ctrl.robot, "ee_frame", None)),
        "nq": n,
        "gains_policy": gains if gains is not None else (
            str(scenario.steering.gains) if scenario is not None else "controller"),
        "gains": _json_gains(ctrl.gains),
        "alpha1_law": {o: "pointwise" if is_pointwise(g) else "uniform"
                       for o, g in ctrl.gains.items()},
        "pd": {"kp": list(map(float, ctrl.pd.kp)), "kd": list(map(float, ctrl.pd.kd)),
               "target": list(map(float, ctrl.pd.target)),
               "gravity_compensation": ctrl.pd.robot is not None},
        "function": {"name": f"{C_PREFIX}{FUNCTION_NAME}", "inputs": {"q": n, "dq": n},
                     "outputs": {"u": n}, "c_signature": _signature(n)},
        "files": ["vpf_controller.c", "vpf_controller.h"]
        + ([_lean.DATA_FILE] if tables is not None else []),
        "tables": tables,
        "casadi": str(getattr(ca, "__version__", "unknown")),
    }
    (out / "controller.json").write_text(json.dumps(meta, indent=2) + "\n")
    (out / "README.md").write_text(_readme(meta))
    return out / "vpf_controller.c"


def _scenario(source, gains: str | None):
    from vpf_sym.exceptions import InputError
    from vpf_sym.scenario import load_scenario

    scenario = source if hasattr(source, "steering") else load_scenario(source, check=False)
    if gains is None:
        return scenario
    if gains not in ("default", "certified"):
        raise InputError(f"gains must be 'default' or 'certified', got '{gains}'")
    return replace(scenario, steering=replace(scenario.steering, gains=gains))


def _readme(meta: dict) -> str:
    n = meta["nq"]
    lines = [
        f"# vpf_sym controller: {meta['scenario']}",
        "",
        f"CasADi {meta['casadi']} C code of `u(q, dq)` (mode `{meta['mode']}`, {meta['space']} "
        f"space, {meta['field_dim']}-D field, nq = {n}). Library code, no `main`.",
        "",
        "```c",
        '#include "vpf_controller.h"',
        f"/* arg = {{q[{n}], dq[{n}]}}, res = {{u[{n}]}}; returns 0 on success */",
        meta["function"]["c_signature"] + ";",
        "```",
        "",
        f"Call with `arg = {{q, dq}}`, `res = {{u}}` (arrays of {n} doubles), work arrays sized",
        f"by `{C_PREFIX}u_work(&sz_arg, &sz_res, &sz_iw, &sz_w)` (`arg` with `sz_arg` entries).",
        "Build: `gcc -O2 -shared -fPIC vpf_controller.c -o libvpf_controller.so -lm`.",
        "",
    ]
    tab = meta.get("tables")
    if tab:
        lines += [
            f"The N-D field tables ({sum(tab['entries'])} values) are not in the C code: they "
            f"are the data file `{tab['file']}` ({tab['bytes']} bytes, little-endian), loaded "
            "once before the first call:",
            "",
            "```c",
            f'if (vpf_init("path/to/{tab["file"]}") != 0) {{ /* not loaded: see below */ }}',
            "/* ... vpf_u(arg, res, iw, w, 0) as above; vpf_free() releases the tables */",
            "```",
            "",
            "`vpf_init` returns 0 when loaded, 1 cannot open, 2 not a table file, 3 wrong "
            "layout or size, 4 checksum mismatch (a file of another export, or damaged), "
            "5 out of memory, 6 `casadi_real` is not a double; `vpf_u` returns 1 before a "
            "successful `vpf_init`. Keep the data file with the C code it was exported with "
            f"(checksum {tab['checksum']}).",
            "",
        ]
    lines += [
        f"Gains (`{meta['gains_policy']}`), per obstacle:",
        "",
        "```json",
        json.dumps(meta["gains"], indent=2),
        "```",
        "",
    ]
    pw = [o for o, law in meta["alpha1_law"].items() if law == "pointwise"]
    if pw:
        lines += [f"Pointwise obstacles ({', '.join(pw)}): `alpha1` is the cap, "
                  "`alpha1' = min(alpha1, (-phi_n)_+ / m_Q + alpha1_eps)` from the PD drift at "
                  "the state (MATH.md §4), and the `c_qdot` brake acts on inward normal speed "
                  "only.", ""]
    lines += ["PD: " + json.dumps(meta["pd"]), ""]
    return "\n".join(lines)
