"""Running the RTL in Verilator under cocotb: toolchain set-up, cached builds, regressions."""
