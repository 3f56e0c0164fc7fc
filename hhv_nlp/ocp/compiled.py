"""Interval models compiled to machine code, kept in an on-disk cache.

An IPOPT iteration of the envelope method spends most of its time evaluating the interval models' Hessian,
Jacobian and gradient in CasADi's virtual machine (on the duty cycle about 58 ms of a 145 ms iteration for the
Hessian alone). The same SX functions written out as C by CasADi's code generator and compiled with the
system's C compiler evaluate about 4x faster. Compiling takes about 1 s per interval model, so the shared
libraries are kept in a cache keyed by a hash of their source: the interval models depend on the truck, its
design and the fidelity, not on the cycle, so a second run of the same truck on any cycle compiles nothing.

Problems of at least MIN_INTERVALS intervals are compiled. Where no C compiler is found, or a compile fails, the
models stay in the virtual machine (the same values; a note says so). ``HHV_NLP_CACHE`` sets the cache folder
(default ``~/.cache/hhv_nlp/compiled``).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import casadi as ca

from hhv_nlp.ocp.separable import IntervalDerivatives

# compiling costs about 1 s per interval model (once per truck, design and fidelity); it pays off on whole cycles,
# while a short cycle's solve takes seconds in the virtual machine
MIN_INTERVALS = 500
CFLAGS = ("-O1", "-shared", "-fPIC")  # -O1: 4x the virtual machine's speed; -O2/-O3 compile longer, run no faster
COMPILE_TIMEOUT_S = 300.0


@dataclass
class CompileReport:
    """What :func:`compiled_derivatives` did: models compiled now, taken from the cache, left interpreted."""

    compiled: int = 0
    cached: int = 0
    interpreted: int = 0
    reason: str = ""  # why models were left interpreted (no compiler, a failed compile)


def cache_dir() -> Path:
    """The folder of the compiled models (``HHV_NLP_CACHE``, default ``~/.cache/hhv_nlp/compiled``)."""
    root = os.environ.get("HHV_NLP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "hhv_nlp" / "compiled"


def compiler() -> str | None:
    """The C compiler to use (``CC``, else cc or gcc on the PATH), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return name
    return None


def _source(d: IntervalDerivatives) -> str:
    cg = ca.CodeGenerator("interval_model.c", {"with_header": False})
    # jac_values beside values: CasADi's nlpsol differentiates the NLP's f and g once when it is created (for
    # the multipliers at the solution); a compiled function found with its Jacobian in the library allows that
    for f in (d.values, d.values.jacobian(), d.gradient, d.jacobian, d.hessian):
        cg.add(f)
    return cg.dump()


@lru_cache(maxsize=8)
def _compiler_identity(cc: str) -> str:
    """The first line of ``cc --version`` (which compiler, which version), or the name where it prints none."""
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return cc
    return (out.splitlines() or [cc])[0]


def _library(source: str, cc: str, identity: str, fresh: bool = False) -> tuple[Path, bool]:
    """(path of the shared library of ``source``, whether it was in the cache); compiles it if needed, or always
    with ``fresh`` (a cached library that did not load)."""
    key = hashlib.sha256("\0".join([source, identity, sys.platform, platform.machine(), *CFLAGS,
                                     ca.__version__]).encode()).hexdigest()[:32]
    folder = cache_dir()
    lib = folder / f"interval_{key}.so"
    if lib.exists() and not fresh:
        return lib, True
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        c_file, out = Path(tmp) / "model.c", Path(tmp) / "model.so"
        c_file.write_text(source)
        subprocess.run([cc, *CFLAGS, str(c_file), "-o", str(out)], check=True, capture_output=True,
                       timeout=COMPILE_TIMEOUT_S)
        os.replace(out, lib)  # atomic: a run beside this one sees the whole library or none
    return lib, False


def _load(d: IntervalDerivatives, lib: Path) -> IntervalDerivatives:
    path = str(lib)
    return replace(d, values=ca.external(d.values.name(), path), gradient=ca.external(d.gradient.name(), path),
                   jacobian=ca.external(d.jacobian.name(), path), hessian=ca.external(d.hessian.name(), path))


def compiled_derivatives(models: list[IntervalDerivatives]) -> tuple[list[IntervalDerivatives], CompileReport]:
    """The same interval models with their derivative functions compiled (cached), compiled side by side on the
    machine's cores; a model whose compile fails, or every model where there is no compiler, stays as it was."""
    report = CompileReport()
    cc = compiler()
    if cc is None:
        report.interpreted, report.reason = len(models), "no C compiler found"
        return list(models), report
    try:
        sources = [_source(d) for d in models]
    except RuntimeError as err:  # CasADi could not write a model as C
        report.interpreted, report.reason = len(models), f"code generation failed: {_first_line(err)}"
        return list(models), report
    identity = _compiler_identity(cc)

    def build(src: str, fresh: bool = False):
        try:
            return _library(src, cc, identity, fresh)
        except subprocess.CalledProcessError as err:
            return RuntimeError(f"compile failed: {_first_line(err.stderr or err)}")
        except (OSError, RuntimeError, subprocess.SubprocessError) as err:  # no cache folder, no home, timeout
            return RuntimeError(f"compile failed: {_first_line(err)}")

    with ThreadPoolExecutor(max_workers=max(1, min(len(models), _cores()))) as pool:
        built = list(pool.map(build, sources))
    out = []
    for d, src, b in zip(models, sources, built, strict=True):
        loaded = None
        for attempt in range(2):
            if isinstance(b, Exception):
                break
            lib, hit = b
            try:
                loaded = _load(d, lib)
                break
            except RuntimeError as err:  # a cached library that does not load (truncated, another machine's)
                b = RuntimeError(f"compiled model did not load: {_first_line(err)}")
                if attempt == 0:
                    b = build(src, fresh=True)
        if loaded is None:
            out.append(d)
            report.interpreted += 1
            report.reason = str(b)
            continue
        out.append(loaded)
        report.cached += hit
        report.compiled += not hit
    return out, report


def _cores() -> int:
    """The cores this process may use (its affinity where the system reports one)."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity else (os.cpu_count() or 1)


def _first_line(err) -> str:
    text = err.decode(errors="replace") if isinstance(err, bytes) else str(err)
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return lines[0][:200] if lines else type(err).__name__
