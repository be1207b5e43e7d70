"""Lean C export of controllers with N >= 5 table fields: the tables as a data file (private).

CasADi embeds an interpolant's values in the generated C as a constant array: the dense
orthant tables of :mod:`~vpf_sym.control._spatial_nd` are 144k entries at N = 5 and 1.2M at
N = 6 (a 30 MB C file). Here the tables become run-time data instead:

* the SX twin is built inside ``_sx_nd_tables.gather_tables``, which
  records per stencil the ``4^N`` flat table indices (SX of ``q, dq``) and a symbol for the
  entries; two SX functions result, ``idx(q, dq)`` and ``law(q, dq, entries)``;
* an MX function ``vpf_u_core(q, dq, table_0, ...)`` evaluates ``idx``, gathers
  ``table_k[idx]`` by CasADi's parametric indexing (the generated C reads the table through
  its input pointer, no copy; an index outside the table gives NaN) and evaluates ``law``.
  The arithmetic is that of the embedded twin, so the values are the same;
* :func:`write_tables` writes the tables to ``vpf_controller_tables.bin`` and
  :func:`c_wrapper` appends to the C file ``vpf_init(path)`` (reads and checks that file),
  ``vpf_free()``, and ``vpf_u`` / ``vpf_u_work`` with the signature of the embedded export
  (``vpf_u`` fills the table pointers into ``arg[2 ..]`` and calls ``vpf_u_core``).

Data file (little-endian): ``b"VPFTAB01"``, ``uint64`` number of tables ``K``, ``K`` sizes
(entries), ``uint64`` checksum, then the ``float64`` entries of every table (levels fastest,
the layout ``F.ravel()`` of :mod:`._sx_spatial_nd`). Checksum: ``sum_k bits_k (2k + 1) mod
2^64`` over the entries' IEEE bit patterns ``bits_k`` (``k`` the global entry index), also
compiled into the C code: ``vpf_init`` refuses a file of another export. Return codes of
``vpf_init``: 0 loaded, 1 cannot open, 2 not a table file, 3 wrong layout or size, 4 checksum
mismatch (another export's or a damaged file), 5 out of memory, 6 ``casadi_real`` is not an
8-byte double. ``vpf_u`` returns 1 before a successful ``vpf_init``.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

MAGIC = b"VPFTAB01"
DATA_FILE = "vpf_controller_tables.bin"
CORE_NAME = "vpf_u_core"


def lean_core(q: ca.SX, dq: ca.SX, u: ca.SX, sink: list) -> tuple[ca.Function, list, list]:
    """``(vpf_u_core, tables, names)`` from the twin ``u(q, dq)`` built inside
    :func:`~vpf_sym.control._sx_nd_tables.gather_tables` with the recorded lookups ``sink``
    (non-empty): the MX core ``(q, dq, table_0, ...) -> u``, the flat tables (one per field
    table, in input order) and their names."""
    tables: list = []
    slot: dict[int, int] = {}
    for g in sink:  # one input per field table (F1 and F2 of each obstacle)
        if id(g.source) not in slot:
            slot[id(g.source)] = len(tables)
            tables.append(g)
    idx_fn = ca.Function("vpf_idx", [q, dq], [g.idx for g in sink])
    law = ca.Function("vpf_law", [q, dq] + [g.vals for g in sink], [u])
    n = q.shape[0]
    Q, DQ = ca.MX.sym("q", n), ca.MX.sym("dq", n)
    data = [t.data for t in tables]
    T = [ca.MX.sym(f"table{k}", len(d)) for k, d in enumerate(data)]
    idx = idx_fn.call([Q, DQ])
    vals = [T[slot[id(g.source)]][idx[j]] for j, g in enumerate(sink)]
    U = law.call([Q, DQ] + vals)[0]
    names = [f"table{k}" for k in range(len(T))]
    core = ca.Function(CORE_NAME, [Q, DQ] + T, [U], ["q", "dq"] + names, ["u"])
    return core, data, [t.name for t in tables]


def checksum(data: list[np.ndarray]) -> int:
    """``sum_k bits_k (2k + 1) mod 2^64`` over all entries (module docstring)."""
    total, start = 0, 0
    for d in data:
        bits = np.ascontiguousarray(d, dtype="<f8").view("<u8")
        k = np.arange(start, start + len(bits), dtype=np.uint64)
        part = np.sum(bits * (np.uint64(2) * k + np.uint64(1)), dtype=np.uint64)  # wraps
        total = (total + int(part)) % 2**64
        start += len(bits)
    return total


def write_tables(path: Path, data: list[np.ndarray]) -> int:
    """Write the data file (module docstring); return its checksum."""
    chk = checksum(data)
    head = np.array([len(data)] + [len(d) for d in data] + [chk], dtype="<u8")
    with open(path, "wb") as fh:
        fh.write(MAGIC)
        fh.write(head.tobytes())
        for d in data:
            fh.write(np.ascontiguousarray(d, dtype="<f8").tobytes())
    return chk


def c_wrapper(sizes: list[int], chk: int) -> str:
    """C code appended to the generated file: ``vpf_init``, ``vpf_free``, ``vpf_u``,
    ``vpf_u_work`` (module docstring)."""
    k = len(sizes)
    return f"""
/* ---- vpf_sym lean export: the N-D field tables are data ({DATA_FILE}), ---- */
/* ---- loaded once by vpf_init(path); vpf_u then calls {CORE_NAME}.     ---- */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define VPF_N_TABLES {k}
static const uint64_t vpf_table_sizes[VPF_N_TABLES] = {{{", ".join(f"{s}ULL" for s in sizes)}}};
static const uint64_t vpf_table_checksum = {chk}ULL;
static casadi_real* vpf_table_data = 0;
static const casadi_real* vpf_tables[VPF_N_TABLES];

CASADI_SYMBOL_EXPORT void vpf_free(void) {{
  free(vpf_table_data);
  vpf_table_data = 0;
}}

CASADI_SYMBOL_EXPORT int vpf_init(const char* path) {{
  FILE* fh;
  char magic[8];
  uint64_t head[VPF_N_TABLES + 2], total = 0, sum = 0, bits, k;
  casadi_real* data;
  int i;
  if (sizeof(casadi_real) != 8) return 6;
  for (i = 0; i < VPF_N_TABLES; ++i) total += vpf_table_sizes[i];
  fh = fopen(path, "rb");
  if (!fh) return 1;
  if (fread(magic, 1, 8, fh) != 8 || memcmp(magic, "{MAGIC.decode()}", 8) != 0) {{
    fclose(fh);
    return 2;
  }}
  if (fread(head, 8, VPF_N_TABLES + 2, fh) != VPF_N_TABLES + 2 || head[0] != VPF_N_TABLES) {{
    fclose(fh);
    return 3;
  }}
  for (i = 0; i < VPF_N_TABLES; ++i) {{
    if (head[1 + i] != vpf_table_sizes[i]) {{
      fclose(fh);
      return 3;
    }}
  }}
  if (head[1 + VPF_N_TABLES] != vpf_table_checksum) {{
    fclose(fh);
    return 4;
  }}
  data = (casadi_real*) malloc(total * sizeof(casadi_real));
  if (!data) {{
    fclose(fh);
    return 5;
  }}
  if (fread(data, sizeof(casadi_real), total, fh) != total || fgetc(fh) != EOF) {{
    free(data);
    fclose(fh);
    return 3;
  }}
  fclose(fh);
  for (k = 0; k < total; ++k) {{
    memcpy(&bits, data + k, 8);
    sum += bits * (2 * k + 1);
  }}
  if (sum != vpf_table_checksum) {{
    free(data);
    return 4;
  }}
  vpf_free();
  vpf_table_data = data;
  for (i = 0, k = 0; i < VPF_N_TABLES; ++i) {{
    vpf_tables[i] = data + k;
    k += vpf_table_sizes[i];
  }}
  return 0;
}}

CASADI_SYMBOL_EXPORT int vpf_u_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                    casadi_int* sz_w) {{
  return {CORE_NAME}_work(sz_arg, sz_res, sz_iw, sz_w);
}}

CASADI_SYMBOL_EXPORT int vpf_u(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                               casadi_real* w, int mem) {{
  int i;
  if (!vpf_table_data) return 1;
  for (i = 0; i < VPF_N_TABLES; ++i) arg[2 + i] = vpf_tables[i];
  return {CORE_NAME}(arg, res, iw, w, mem);
}}
"""


HEADER = f"""
/* vpf_sym lean export: call vpf_init("path/to/{DATA_FILE}") once (0 = loaded), then vpf_u. */
#ifdef __cplusplus
extern "C" {{
#endif
int vpf_init(const char* path);
void vpf_free(void);
int vpf_u(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);
int vpf_u_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw, casadi_int* sz_w);
#ifdef __cplusplus
}}
#endif
"""
