"""``python -m rtl_bridge.lint``: ``verilator --lint-only -Wall`` on the core (default parameters, the 640x480
and 1280x720 configurations, and the small memory-port queues of tests/test_rtl_memory_port.py); prints what
Verilator reports and exits non-zero if it reports anything."""

from __future__ import annotations

import subprocess
import sys

from rtl_bridge.build import RTL_DIR, TOP, _tool_env, rtl_sources

CONFIGS = ([], ["-GW=640", "-GH=480"], ["-GW=1280", "-GH=720"], ["-GRQB=2", "-GWQB=3"])


def run_lint() -> str:
    """Lint every configuration; returns Verilator's combined messages ('' when clean)."""
    env = _tool_env()
    msgs = []
    for params in CONFIGS:
        cmd = ["perl", f"{env['VERILATOR_ROOT']}/bin/verilator", "--lint-only", "-Wall", "--quiet", f"-I{RTL_DIR}",
               "--top-module", TOP, *params, *[str(p) for p in rtl_sources()]]
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        text = (r.stdout + r.stderr).strip()
        if r.returncode != 0 or text:
            msgs.append(f"[{' '.join(params) or 'defaults'}]\n{text}")
    return "\n".join(msgs)


def main() -> int:
    out = run_lint()
    if out:
        print(out)
        return 1
    print(f"verilator --lint-only -Wall: clean ({len(rtl_sources())} files, {len(CONFIGS)} configurations)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
