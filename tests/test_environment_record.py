"""What a run records about the machine that decides its last bits (product/run/summary.py):
the CPU's model name, its family, model, stepping and microcode, its kernel-choosing flags and
the BLAS numpy runs, each read here independently of the code that records them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hzd_mj.product.run import summary

CPUINFO = Path("/proc/cpuinfo")


def _first_block() -> dict[str, str]:
    out: dict[str, str] = {}
    for line in CPUINFO.read_text(errors="replace").splitlines():
        if not line.strip():
            break
        key, _, value = line.partition(":")
        out.setdefault(key.strip(), value.strip())
    return out


@pytest.mark.skipif(not CPUINFO.is_file(), reason="no /proc/cpuinfo on this platform")
def test_the_environment_names_the_cpus_generation_and_flags():
    env = summary.environment()
    block = _first_block()
    assert env["cpu"] == block["model name"]
    for key, name in (("cpu family", "family"), ("model", "model"), ("stepping", "stepping"), ("microcode", "microcode")):
        if key in block:
            assert f"{name} {block[key]}" in env["cpu_id"], (key, env["cpu_id"])
    flags = set(block.get("flags", "").split())
    assert env["cpu_flags"].split() == [f for f in summary.CPU_FLAGS if f in flags]


def test_the_blas_named_is_the_one_numpy_reports():
    """numpy's own build information names the BLAS it links; the recorded kernel is that library's."""
    blas = summary.environment()["blas"]
    info = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    if "openblas" not in str(info.get("name", "")).lower():
        pytest.skip(f"numpy links {info.get('name')}, not OpenBLAS")
    assert blas is not None and blas.startswith("OpenBLAS ") and str(info["version"]).split(".")[:2] == blas.split()[1].split(".")[:2]
