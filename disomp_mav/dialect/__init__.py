"""The DISOMP MAVLink dialect: ``disomp.xml`` here, generated into pymavlink's Python by
pymavlink's own generator (mavgen) at run time, into a cache folder keyed by the hash of the
XML files that go into it, and imported from there.

Reproducible: the same XML and the same pymavlink give byte-identical generated code (the
generator's output has no timestamps), and :func:`build` can write it anywhere to compare.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import io
import os
import shutil
import sys
import tempfile
from pathlib import Path

__all__ = ["build", "load", "XML", "MESSAGE_IDS"]

XML = Path(__file__).resolve().parent / "disomp.xml"
MESSAGE_IDS = range(53100, 53200)
_INCLUDES = ("ardupilotmega.xml", "common.xml", "minimal.xml", "standard.xml", "uAvionix.xml", "icarous.xml",
             "loweheiser.xml", "cubepilot.xml", "csAirLink.xml")
_module = None


def _pymavlink_xml_dir() -> Path:
    import pymavlink

    return Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"


def build(out_py: str | Path) -> Path:
    """Generate the dialect's Python module (MAVLink 2) at ``out_py``."""
    from pymavlink.generator import mavgen

    out_py = Path(out_py)
    with tempfile.TemporaryDirectory() as tmp:
        src = _pymavlink_xml_dir()
        for name in _INCLUDES:
            if (src / name).exists():
                shutil.copy(src / name, Path(tmp) / name)
        shutil.copy(XML, Path(tmp) / XML.name)
        opts = mavgen.Opts(str(Path(tmp) / "disomp"), wire_protocol="2.0", language="Python3", validate=False)
        log = io.StringIO()
        with contextlib.redirect_stdout(log):
            ok = mavgen.mavgen(opts, [str(Path(tmp) / XML.name)])
        if ok is False or not (Path(tmp) / "disomp.py").exists():
            raise RuntimeError(f"mavgen could not build the dialect: {log.getvalue().strip().splitlines()[-1:]}")
        out_py.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(tmp) / "disomp.py", out_py)
    return out_py


def _cache_path() -> Path:
    h = hashlib.sha256(XML.read_bytes())
    src = _pymavlink_xml_dir()
    for name in _INCLUDES:
        if (src / name).exists():
            h.update((src / name).read_bytes())
    name = f"disomp_{h.hexdigest()[:16]}.py"
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "disomp-mav" / "dialect"
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError:  # no writable home: the temporary folder will do
        base = Path(tempfile.gettempdir()) / "disomp-mav-dialect"
        base.mkdir(parents=True, exist_ok=True)
    return base / name


def _compile(path: Path) -> None:
    """Byte-compile the module once, even where PYTHONDONTWRITEBYTECODE is set: compiling
    its 2 MB of source would cost every process that speaks MAVLink most of a second."""
    import py_compile

    cached = Path(importlib.util.cache_from_source(str(path)))
    if cached.exists():
        return
    with contextlib.suppress(OSError, py_compile.PyCompileError):  # a read-only cache compiles in memory instead
        py_compile.compile(str(path), cfile=str(cached), doraise=True)


def load():
    """The generated dialect module (``MAVLink``, ``MAVLink_disomp_target_report_message``, ...)."""
    global _module
    if _module is not None:
        return _module
    path = _cache_path()
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp.py")
        build(tmp)
        os.replace(tmp, path)  # atomic: two processes building at once both end with a whole file
    _compile(path)
    spec = importlib.util.spec_from_file_location("disomp_mavlink_dialect", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    _module = mod
    return mod
