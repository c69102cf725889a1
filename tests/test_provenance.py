"""What every result JSON says about the machine: enough to tell apart CPUs that train other weights."""

from pathlib import Path

from eval.provenance import cpu_model, machine

CPUINFO = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 25
model\t\t: 1
model name\t: AMD EPYC
flags\t\t: fpu avx2 fma

processor\t: 1
vendor_id\t: AuthenticAMD
cpu family\t: 26
model\t\t: 2
model name\t: AMD EPYC other
"""


def test_cpu_model_names_the_family_and_model_of_the_first_processor(tmp_path: Path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text(CPUINFO)
    assert cpu_model(cpuinfo) == "AMD EPYC, family 25 model 1"


def test_cpu_model_without_family_numbers_keeps_the_name(tmp_path: Path):
    cpuinfo = tmp_path / "cpuinfo"
    cpuinfo.write_text("processor\t: 0\nmodel name\t: Some CPU\n")
    assert cpu_model(cpuinfo) == "Some CPU"


def test_machine_names_torchs_cpu_kernels():
    import torch

    assert f"; torch {torch.backends.cpu.get_cpu_capability()})" in machine()
