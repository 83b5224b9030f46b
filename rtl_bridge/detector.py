"""``rtl``: the verilated Verilog core in the loop, behind the Detector protocol.

The same MotionDriver and register quantisation as ``fixed`` (detector/fixed_point.py) turn FrameMotion and
GmmParams into the core's integer registers, so ``rtl`` and ``fixed`` agree bit for bit. The core is built for the
first frame's (H, W) on first use (rtl_bridge/build.py; cached). Per frame the C++ harness streams the pixels,
models the external GMM memory and returns the median-filtered mask, the boxes (sorted here by (y0, x0, y1, x1,
area)) and the simulated cycle count (DetectorStats.cycles).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from detector.base import as_camera_frame, check_motion
from detector.fixed_point import CoreRegisters, FrameRegisters, MotionDriver
from detector.params import GmmParams
from detector.types import Box, CameraFrame, Detections, DetectorStats, FrameMotion
from rtl_bridge.build import CoreConfig, default_table_bits, load

MAX_MEM_LATENCY = 4096
MAX_MEM_STALL = 0.95


def check_memory_model(who: str, mem_latency, mem_stall, mem_seed) -> None:
    """One clear error per bad memory-model setting: the parameter, the expected range, what was found."""
    if isinstance(mem_latency, bool) or not isinstance(mem_latency, (int, np.integer)) or \
            not 1 <= mem_latency <= MAX_MEM_LATENCY:
        raise ValueError(f"{who}: expected mem_latency an integer in 1..{MAX_MEM_LATENCY} cycles, found "
                         f"{mem_latency!r}")
    if isinstance(mem_stall, bool) or not isinstance(mem_stall, (int, float, np.integer, np.floating)) or \
            not 0.0 <= float(mem_stall) <= MAX_MEM_STALL:
        raise ValueError(f"{who}: expected mem_stall a probability in [0, {MAX_MEM_STALL}], found {mem_stall!r}")
    if isinstance(mem_seed, bool) or not isinstance(mem_seed, (int, np.integer)) or not 0 <= mem_seed < 2**32:
        raise ValueError(f"{who}: expected mem_seed an integer in 0..2^32-1, found {mem_seed!r}")


class RtlCore:
    """One verilated core instance (one VerilatedContext + model + external memory), for frames of (H, W).

    ``run(gray, fr)`` → (mask (H, W) bool, boxes tuple[Box] sorted, cycles int). ``model()``: the GMM state the
    last frame wrote to the external memory. ``close()`` calls the model's final(); the object is also a context
    manager. ``power_up_seed``: 0 = the core's registers and memories and the external memory start at zero;
    otherwise at pseudo-random values from this seed (then the harness's reset), as hardware without initialisation.
    The external memory behind the core's valid/ready port (rtl/README.md, "Memory port"): ``mem_latency`` read
    latency in cycles (1..4096; 1 = a synchronous SRAM), ``mem_stall`` the probability per cycle of each stall
    (read request not accepted, read response withheld, write not accepted; 0..0.95), ``mem_seed`` the stalls'
    seed (reproducible). ``mem_stats()``: the last frame's memory traffic counters.
    """

    def __init__(self, cfg: CoreConfig, regs: CoreRegisters, power_up_seed: int = 0, mem_latency: int = 1,
                 mem_stall: float = 0.0, mem_seed: int = 1):
        check_memory_model("RtlCore", mem_latency, mem_stall, mem_seed)
        self.cfg = cfg
        self.regs = regs
        self.mem_latency = int(mem_latency)
        self.mem_stall = float(mem_stall)
        mod = load(cfg)
        self._h = mod.Harness(int(power_up_seed) & 0xFFFFFFFF, self.mem_latency, self.mem_stall,
                              int(mem_seed) & 0xFFFFFFFF)
        self._h.configure(regs.alpha_w_q15, regs.w0_q15, regs.s0_q4, regs.min_var_q4, regs.d2_q4, regs.t_q8,
                          regs.min_area_px)
        self.n_labels_last = 0

    def run(self, gray: np.ndarray, fr: FrameRegisters, input_gap_rate: float = 0.0,
            gap_seed: int = 1) -> tuple[np.ndarray, tuple[Box, ...], int]:
        """Stream one (H, W) uint8 frame with frame registers ``fr``. ``input_gap_rate`` in [0, 1): the share of
        cycles on which the pixel source is not valid (pseudo-random, seeded by ``gap_seed``)."""
        if not 0.0 <= input_gap_rate < 1.0:
            raise ValueError(f"RtlCore.run: expected input_gap_rate in [0, 1), found {input_gap_rate}")
        permille = int(round(input_gap_rate * 1000))
        # a bound that only a hung core reaches: the frame's clocks stretched by the input gaps, the stalls (each
        # of three channels) and a read latency beyond what the read queue covers at one pixel per clock
        slow = max(1.0, (self.mem_latency + 8) / (1 << self.cfg.read_queue_bits))
        max_cycles = int((64 * self.cfg.width * self.cfg.height * slow + 10_000_000)
                         / ((1.0 - input_gap_rate) * (1.0 - self.mem_stall) ** 3))
        mask, boxes, cycles, proto_err, overflow, n_labels = self._h.run_frame(
            np.ascontiguousarray(gray, dtype=np.uint8), int(fr.dx_q8), int(fr.dy_q8), bool(fr.bypass),
            bool(fr.init), max_cycles, permille, int(gap_seed) & 0xFFFFFFFF)
        if proto_err:
            raise RuntimeError("rtl: the core flagged a pixel-stream protocol error (sof/eol out of place)")
        if overflow:
            raise RuntimeError(f"rtl: the boundary finder ran out of labels or edges ({n_labels} labels, "
                               f"label_bits={self.cfg.label_bits}, edge_bits={self.cfg.edge_bits}); "
                               "build with larger label_bits/edge_bits")
        self.n_labels_last = int(n_labels)
        out = [Box(int(b[0]), int(b[1]), int(b[2]), int(b[3]), int(b[4])) for b in boxes]
        out.sort(key=lambda b: (b.y0, b.x0, b.y1, b.x1, b.area_px))
        return mask.astype(bool), tuple(out), int(cycles)

    def mem_stats(self) -> dict:
        """The last frame's memory traffic: reads, writes, the cycles the core waited on each channel
        (ar_stall_cycles, w_stall_cycles, r_withheld_cycles), peak read-queue level, write credits and reads in
        flight, and the model's latency and stall probability."""
        return dict(self._h.mem_stats())

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(w Q1.15, m Q8.8, s² Q12.4), each (H, W, K) uint16: the words the last frame wrote to the external
        memory (as FixedPointGmmDetector.model())."""
        a = self._h.model()
        return a[..., 0].copy(), a[..., 1].copy(), a[..., 2].copy()

    def inject_eol_fault(self, row: int) -> None:
        """For the next frame only, move row ``row``'s end-of-line flag one pixel early: the core must flag a
        protocol error (run() raises)."""
        self._h.set_eol_fault(int(row))

    def trace_open(self, path: str | Path) -> None:
        self._h.trace_open(str(path))

    def trace_close(self) -> None:
        self._h.trace_close()

    def close(self) -> None:
        if self._h is not None:
            self._h.close()
            self._h = None

    def __enter__(self) -> RtlCore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RtlDetector:
    """``rtl``: the Verilog core through Verilator. Bit-exact with ``fixed`` (same parameters and mode).

    Parameters: ``params`` (GmmParams) or its fields as keywords; ``mode`` "interpolate" (``sw``, default) or
    "carry" (``sw-carry``: the interpolator bypass bit set, integer shifts, remainder carried by the driver);
    ``label_bits``/``edge_bits`` size the boundary finder's tables (2^bits labels/edges per frame; default from
    the frame size, rtl_bridge.build.default_table_bits);
    ``trace_frames``: frame numbers (0 = first after reset) to record to ``trace_dir`` as VCD, or FST with
    ``trace_format="fst"`` (this selects a separate cached build with tracing compiled in). ``defines``: Verilog
    defines of the build (rtl_bridge.build.CoreConfig.defines, e.g. a deliberate fault; a separate cached build). ``input_gap_rate``: share of cycles on which the harness holds
    pix_valid low (exercises the handshake; the results do not change, the cycle count does). ``mem_latency``,
    ``mem_stall``, ``mem_seed``: the external memory model behind the core's memory port (as RtlCore; the results
    do not change, the cycle count does); ``read_queue_bits``/``write_queue_bits``: the port's queue depths
    (rtl_bridge.build.CoreConfig; a separate cached build when not the defaults).
    ``process(frame, motion)`` → Detections (mask (H, W) bool, sorted boxes, stats.cycles = clocks of the frame).
    """

    def __init__(self, params: GmmParams | None = None, *, mode: str = "interpolate", label_bits: int | None = None,
                 edge_bits: int | None = None, trace_frames: tuple[int, ...] | list[int] = (),
                 trace_dir: str | Path | None = None, trace_format: str = "vcd", defines: tuple[str, ...] = (),
                 input_gap_rate: float = 0.0, mem_latency: int = 1, mem_stall: float = 0.0, mem_seed: int = 1,
                 read_queue_bits: int = 5, write_queue_bits: int = 7, name: str | None = None, **param_kwargs):
        if params is not None and param_kwargs:
            raise ValueError(f"RtlDetector: expected params or keyword parameters, found both ({sorted(param_kwargs)})")
        self.params = params if params is not None else GmmParams.from_kwargs(**param_kwargs)
        if self.params.median_window < 3:
            raise ValueError(f"RtlDetector: expected median_window >= 3 (the core's filter), found "
                             f"{self.params.median_window}")
        self.driver = MotionDriver(mode)
        self.mode = mode
        self.name = name or ("rtl" if mode == "interpolate" else "rtl-carry")
        self.regs = CoreRegisters.from_params(self.params)
        self.label_bits = label_bits
        self.edge_bits = edge_bits
        self.trace_frames = frozenset(int(i) for i in trace_frames)
        self.trace_dir = Path(trace_dir) if trace_dir is not None else Path("results") / "rtl_traces"
        self.trace_format = trace_format
        self.defines = tuple(defines)
        CoreConfig(4, 4, trace=bool(self.trace_frames), trace_format=trace_format, defines=self.defines,
                   read_queue_bits=read_queue_bits, write_queue_bits=write_queue_bits)  # checks
        check_memory_model("RtlDetector", mem_latency, mem_stall, mem_seed)
        self.mem_latency, self.mem_stall, self.mem_seed = int(mem_latency), float(mem_stall), int(mem_seed)
        self.read_queue_bits, self.write_queue_bits = read_queue_bits, write_queue_bits
        self._core: RtlCore | None = None
        self._shape: tuple[int, int] | None = None
        self._frame_no = 0
        self.input_gap_rate = float(input_gap_rate)
        self.trace_files: list[Path] = []

    def reset(self) -> None:
        """Forget the model: the next frame is the core's init frame (the core instance is kept)."""
        self.driver.reset()
        self._frame_no = 0

    def _ensure_core(self, shape: tuple[int, int]) -> RtlCore:
        if self._core is None or self._shape != shape:
            if self._core is not None:
                self._core.close()
            h, w = shape
            tb = default_table_bits(w, h)
            cfg = CoreConfig(width=w, height=h, k=self.params.k, median_window=self.params.median_window,
                             label_bits=self.label_bits or tb, edge_bits=self.edge_bits or tb,
                             trace=bool(self.trace_frames), trace_format=self.trace_format,
                             defines=self.defines, read_queue_bits=self.read_queue_bits,
                             write_queue_bits=self.write_queue_bits)
            self._core = RtlCore(cfg, self.regs, mem_latency=self.mem_latency, mem_stall=self.mem_stall,
                                 mem_seed=self.mem_seed)
            self._shape = shape
        return self._core

    def process(self, frame: CameraFrame | np.ndarray, motion: FrameMotion | None) -> Detections:
        """Stream one frame through the core (see the class docstring)."""
        t0 = time.perf_counter()
        frame = as_camera_frame(frame, self._shape if self._frame_no > 0 else None)
        motion = check_motion(motion)
        core = self._ensure_core(frame.gray.shape)
        fr = self.driver.next(motion)
        tracing = self._frame_no in self.trace_frames
        if tracing:
            self.trace_dir.mkdir(parents=True, exist_ok=True)
            path = self.trace_dir / f"{self.name}_frame{self._frame_no:05d}.{self.trace_format}"
            core.trace_open(path)
            self.trace_files.append(path)
        try:
            mask, boxes, cycles = core.run(frame.gray, fr, self.input_gap_rate, self._frame_no + 1)
        finally:
            if tracing:
                core.trace_close()
        self._frame_no += 1
        fg = int(np.count_nonzero(mask))
        return Detections(mask, boxes, DetectorStats(fg, len(boxes), time.perf_counter() - t0, cycles))

    def close(self) -> None:
        """Close the core (calls the model's final()); idempotent."""
        if self._core is not None:
            self._core.close()
            self._core = None
            self._shape = None

    def mem_stats(self) -> dict:
        """The last frame's memory traffic counters (RtlCore.mem_stats)."""
        if self._core is None:
            raise ValueError(f"{self.name}: expected memory statistics, found none (no frame processed)")
        return self._core.mem_stats()

    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The core's GMM state after the last frame, read from the external memory model: (w, m, s²), each
        (H, W, K) uint16 (compare FixedPointGmmDetector.model())."""
        if self._core is None:
            raise ValueError(f"{self.name}: expected a model, found none (no frame processed)")
        return self._core.model()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def make_rtl_carry(**params) -> RtlDetector:
    """``rtl`` in the sw-carry scheme (interpolator bypassed)."""
    return RtlDetector(mode="carry", **params)
