"""The RTL core of the detector (rtl_bridge/rtl/*.v), verilated and bridged into Python.

``rtl_bridge.detector.RtlDetector`` (``make_detector("rtl")``) runs the core through the C++ harness
(csrc/harness.cpp, built and cached by ``rtl_bridge.build``); ``rtl_bridge.synth`` reports its Yosys synthesis,
``rtl_bridge.bench`` its speed, ``rtl_bridge.lint`` its Verilator lint. This package never imports ``sim``.
"""
