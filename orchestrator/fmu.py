"""fmpy-backed slaves: unpack once, instantiate with a logger, map fmpy errors to ours.

Every FMU file is extracted once into a temporary folder (shared by all instances of it) that is
removed when the :func:`open_slaves` context ends; instances are freed there too, whatever
happened. Every instance is instantiated with loggingOn and one logger callback that routes each
message, by the instance name the FMU passes, to the Python logger ``orchestrator.fmu.<instance>``
(status OK -> INFO, Warning/Discard -> WARNING, Error -> ERROR, Fatal -> CRITICAL); the runner
routes those to ``<out>/<instance>.log`` and the CLI, by level, to the console.

fmpy 0.3.32 raises ``FMICallException`` for every status above Warning, fmi2Discard included;
:meth:`FmpySlave.do_step` turns a Discard back into :attr:`StepStatus.DISCARD`.

After fmi2Fatal no function of that FMU is called again, fmi2FreeInstance included (FMI 2.0:
"it is not possible to call any other function for any of the FMU instances"). This is also
what keeps the host alive with pythonfmu 0.7: its fatal path releases the Python slave object
without forgetting it, so a later fmi2FreeInstance releases it twice (measured: SIGSEGV at the
next garbage collection).
"""

from __future__ import annotations

import contextlib
import io
import logging
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from ctypes import byref, c_int, c_size_t, c_void_p
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from fmpy import calloc, extract, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2True,
                       fmi2ValueReference)

from .errors import FmuCallError, FmuLoadError
from .plan import FmuInfo, Value, VarType
from .slave import Slave, SlaveState, StepStatus

if TYPE_CHECKING:
    import numpy as np

#: FMI status -> Python logging level of the FMU's log messages.
STATUS_LEVELS = (logging.INFO, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL,
                 logging.INFO)


_LAST_MESSAGE: dict[str, str] = {}
"""Instance -> first line of its last message of status Warning or worse."""


def _on_message(_env: Any, name: bytes | None, status: int, category: bytes | None,
                message: bytes | None) -> None:
    """The one logger callback of every instance; routes by the instance name it receives."""
    try:
        instance = (name or b"").decode("utf-8", "replace") or "unknown"
        text = (message or b"").decode("utf-8", "replace").rstrip()
        cat = (category or b"").decode("utf-8", "replace")
        level = STATUS_LEVELS[status] if 0 <= status < len(STATUS_LEVELS) else logging.ERROR
        if status >= 1:
            _LAST_MESSAGE[instance] = text.splitlines()[0][:300] if text else ""
        logging.getLogger(f"orchestrator.fmu.{instance}").log(level, "[%s] %s", cat or "-", text)
    except Exception:  # noqa: BLE001 - an exception must never cross the C boundary
        pass


#: Kept alive for the whole process: fmpy's native proxy stores this pointer in a global.
_LOGGER = fmi2CallbackLoggerTYPE(_on_message)


def _make_callbacks() -> fmi2CallbackFunctions:
    """Callback struct whose logger routes to ``orchestrator.fmu.<instance name>``.

    fmpy's native logger proxy (which formats printf-style messages) keeps *one* Python logger
    in a C global, so a per-instance closure would send every message to the instance created
    last; the single dispatcher routes by the instance name the FMU passes instead.
    """
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = _LOGGER
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    try:
        from fmpy.logging import addLoggerProxy
        addLoggerProxy(byref(callbacks))
    except Exception:  # noqa: BLE001 - fall back to unformatted messages
        logging.getLogger("orchestrator.fmu").debug("fmpy logger proxy unavailable")
    return callbacks


class FmpySlave(Slave):
    """A :class:`~orchestrator.slave.Slave` over fmpy's ``FMU2Slave``.

    Parameters
    ----------
    info : FmuInfo
        Instance name, GUID, model identifier, loggingOn.
    unzip_dir : Path
        Folder the FMU was extracted to.
    """

    def __init__(self, info: FmuInfo, unzip_dir: Path) -> None:
        self.name = info.instance
        self.state = SlaveState.INSTANTIATED
        self.fatal = False
        """True once the FMU answered fmi2Fatal: nothing may be called on it any more."""
        self._callbacks = _make_callbacks()
        _LAST_MESSAGE.pop(info.instance, None)
        try:
            self._fmu = FMU2Slave(guid=info.guid, unzipDirectory=str(unzip_dir),
                                  modelIdentifier=info.model_identifier,
                                  instanceName=info.instance)
            self._fmu.instantiate(callbacks=self._callbacks, loggingOn=info.logging)
        except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exception here
            said = self.last_message()
            reason = f"{exc}" + (f" (FMU said: {said})" if said else "")
            if info.generation_tool.lower().startswith("pythonfmu"):
                reason += ("; note: pythonfmu FMUs share this interpreter: two of them whose "
                           "scripts or modules have the same name cannot run in one process")
            raise FmuLoadError(f"{info.instance}: cannot instantiate {info.path}: {reason}") \
                from None
        self._get: dict[str, Callable[[Sequence[int]], list[Any]]] = {
            "Real": self._fmu.getReal, "Integer": self._fmu.getInteger,
            "Boolean": self._fmu.getBoolean, "String": self._fmu.getString}
        self._set: dict[str, Callable[[Sequence[int], Sequence[Any]], None]] = {
            "Real": self._fmu.setReal, "Integer": self._fmu.setInteger,
            "Boolean": self._fmu.setBoolean, "String": self._set_string}
        self._buffers: list[np.ndarray] = []        # what the raw calls' pointers point into
        self._do_step = self._fmu.dll.fmi2DoStep   # called raw in the loop (argtypes by fmpy)
        self._component = self._fmu.component

    def _bare(self, name: str) -> Any:
        """The FMU's function ``name`` as a second ctypes handle without ``argtypes``.

        The raw get/set calls pass ctypes objects only (the component and the buffer as
        ``c_void_p``, the value-reference array, the size as ``c_size_t``), which ctypes hands
        to C as they are. Through fmpy's handles, whose ``argtypes`` declare pointer types,
        ctypes converts each pointer argument with an ``isinstance`` check per call (measured:
        about 1.3 us of a 6.5 us fmi2GetReal of 12 values). fmi2DoStep keeps fmpy's handle:
        its arguments are simple types, whose conversion is cheap.
        """
        dll = self._fmu.dll
        fn = dll._FuncPtr((name, dll))
        fn.restype = c_int
        return fn

    def _set_string(self, vrs: Sequence[int], values: Sequence[Any]) -> None:
        self._fmu.setString(list(vrs), [str(v) for v in values])

    def _error(self, exc: FMICallException, time: float | None) -> FmuCallError:
        if exc.status >= 4:
            self.fatal = True
        return FmuCallError(self.name, exc.function, exc.status, time, self.last_message())

    def last_message(self) -> str:
        """First line of the FMU's last message of status Warning or worse (or '')."""
        return _LAST_MESSAGE.get(self.name, "")

    def _call(self, function: str, call: Callable[[], Any], time: float | None = None) -> Any:
        if self.fatal:
            raise FmuCallError(self.name, function, 4, time, "not called: the FMU is in state "
                                                             "fatal")
        try:
            return call()
        except FMICallException as exc:
            raise self._error(exc, time) from None

    def setup_experiment(self, start_time: float, stop_time: float | None) -> None:
        self._call("fmi2SetupExperiment",
                   lambda: self._fmu.setupExperiment(startTime=start_time, stopTime=stop_time))

    def enter_initialization_mode(self) -> None:
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)

    def get(self, var_type: VarType, vrs: Sequence[int]) -> list[Value]:
        values = self._call(f"fmi2Get{var_type}", lambda: self._get[var_type](list(vrs)))
        if var_type == "String":
            return [v.decode("utf-8") if isinstance(v, bytes) else v for v in values]
        return values

    def set(self, var_type: VarType, vrs: Sequence[int], values: Sequence[Value]) -> None:
        self._call(f"fmi2Set{var_type}", lambda: self._set[var_type](list(vrs), list(values)))

    def _failed(self, function: str, status: int, time: float | None = None) -> FmuCallError:
        """The error of a raw call that answered ``status`` > fmi2Warning (as fmpy's)."""
        if status >= 4:
            self.fatal = True
        return FmuCallError(self.name, function, status, time, self.last_message())

    def _raw(self, function: str, var_type: VarType, vrs: Sequence[int], buf: np.ndarray
             ) -> Callable[[], None]:
        """fmi2Get/Set<type> of ``vrs`` straight from/into ``buf``, arrays built once."""
        name = f"fmi2{function}{var_type}"
        c_fun = self._bare(name)
        component, n = c_void_p(self._component), c_size_t(len(vrs))
        vr_array = (fmi2ValueReference * len(vrs))(*vrs)
        want = "d" if var_type == "Real" else "i"     # C double, C int
        if buf.dtype.char != want or not buf.flags.c_contiguous:
            raise ValueError(f"{name}: needs a contiguous buffer of dtype {want!r}, not "
                             f"{buf.dtype}")
        ptr = c_void_p(buf.ctypes.data)
        self._buffers.append(buf)                # ptr does not hold buf: this instance does

        def call() -> None:
            if self.fatal:
                raise FmuCallError(self.name, name, 4, None, "not called: the FMU is in state "
                                                             "fatal")
            status = c_fun(component, vr_array, n, ptr)
            if status > 1:
                raise self._failed(name, status)
        return call

    def reader(self, var_type: VarType, vrs: Sequence[int], out: np.ndarray
               ) -> Callable[[], None]:
        if var_type == "String":
            return super().reader(var_type, vrs, out)
        return self._raw("Get", var_type, vrs, out)

    def writer(self, var_type: VarType, vrs: Sequence[int], values: np.ndarray
               ) -> Callable[[], None]:
        if var_type == "String":
            return super().writer(var_type, vrs, values)
        return self._raw("Set", var_type, vrs, values)

    def do_step(self, time: float, step: float) -> StepStatus:
        if self.fatal:
            raise FmuCallError(self.name, "fmi2DoStep", 4, time, "not called: the FMU is in "
                                                                 "state fatal")
        status = self._do_step(self._component, time, step, fmi2True)
        if status > 1:
            if status == 2:
                return StepStatus.DISCARD
            raise self._failed("fmi2DoStep", status, time)
        return StepStatus.OK

    def terminate(self) -> None:
        self._call("fmi2Terminate", self._fmu.terminate)

    def free(self) -> None:
        """fmi2FreeInstance and unload the library; skipped after fmi2Fatal (see the module)."""
        if self.state is not SlaveState.FREED and not self.fatal:
            self.state = SlaveState.FREED
            self._fmu.freeInstance()


class FmuStderr(io.TextIOBase):
    """Stands in for ``sys.stderr`` while FMUs run in this interpreter.

    pythonfmu FMUs are Python code in the host's interpreter; what they print to ``sys.stderr``
    (our FMUs print every error message with its traceback there, for hosts that switch FMU
    logging off) would land on the console in the middle of the orchestrator's output. Each
    line goes to the logger ``orchestrator.fmu.stderr`` at INFO instead: into the run's
    ``orchestrator.log``, not onto the console (the FMU's own log messages carry the same text
    to ``<instance>.log``, and the console gets the orchestrator's one-line summary).
    """

    def __init__(self) -> None:
        super().__init__()
        self._log = logging.getLogger("orchestrator.fmu.stderr")
        self._pending = ""

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self._pending += text
        *lines, self._pending = self._pending.split("\n")
        for line in lines:
            if line.strip():
                self._log.info("%s", line)
        return len(text)

    def flush(self) -> None:
        if self._pending.strip():
            self._log.info("%s", self._pending)
        self._pending = ""


@contextlib.contextmanager
def open_slaves(fmus: Sequence[FmuInfo]) -> Iterator[dict[str, FmpySlave]]:
    """Extract each FMU file once, instantiate every instance, free all on exit.

    Parameters
    ----------
    fmus : sequence of FmuInfo
        One per instance.

    Yields
    ------
    dict of str to FmpySlave
        Instance name -> instantiated slave.

    Raises
    ------
    FmuLoadError
        An FMU cannot be extracted or instantiated (the others are freed first).
    """
    tmp = Path(tempfile.mkdtemp(prefix="orchestrator-"))
    slaves: dict[str, FmpySlave] = {}
    log = logging.getLogger("orchestrator.fmu")
    captured = FmuStderr()
    try:
        unzipped: dict[str, Path] = {}
        for info in fmus:
            if info.path not in unzipped:
                target = tmp / f"{len(unzipped)}_{Path(info.path).stem}"
                try:
                    extract(info.path, unzipdir=str(target))
                except Exception as exc:  # noqa: BLE001 - zipfile/OS errors
                    raise FmuLoadError(f"{info.instance}: cannot extract {info.path}: {exc}") \
                        from None
                unzipped[info.path] = target
            with contextlib.redirect_stderr(captured):
                slaves[info.instance] = FmpySlave(info, unzipped[info.path])
            log.info("instantiated %s from %s", info.instance, info.path)
        with contextlib.redirect_stderr(captured):
            yield slaves
    finally:
        captured.flush()
        fatal = {i.path for i in fmus if i.instance in slaves and slaves[i.instance].fatal}
        for info in fmus:
            if info.path in fatal and info.instance in slaves:
                slaves[info.instance].fatal = True   # FMI: no call to any instance of that FMU
        with contextlib.redirect_stderr(captured):
            for name, slave in slaves.items():
                try:
                    slave.free()
                except Exception as exc:  # noqa: BLE001 - freeing must go on for the others
                    log.warning("fmi2FreeInstance of %s failed: %s", name, exc)
        captured.flush()
        shutil.rmtree(tmp, ignore_errors=True)
