"""Named policies: short names for the contract files shipped in config/policies/.

`resolve_policy` accepts a registered name or a path (.yaml contract or .onnx), so
every CLI flag that takes a policy takes either.
"""

from __future__ import annotations

from pathlib import Path

from handoff_tools.config_fields import check_regular_file
from handoff_tools.paths import POLICY_DIR
from handoff_tools.policy.contract import ContractError

# name -> contract file (relative to config/policies/): a YAML contract, or an ONNX file that
# carries its contract in its metadata (`handoff export`)
REGISTRY: dict[str, str] = {
    "holosoma-g1-walk": "holosoma_g1_walk.yaml",
    # the composite whole-body controller: the walker + masked arm observations + wrist IK
    # (+ stance height); the planner's default controller
    "holosoma-g1-wbc": "holosoma_g1_wbc.yaml",
    "handoff-student-template": "handoff_student.template.yaml",
    # the holosoma walker distilled into the HANDOFF student on CPU (results/training/cpu_demo3/)
    "handoff-student-cpu-demo": "handoff_student_cpu_demo.onnx",
}


def registered_names() -> list[str]:
    return sorted(REGISTRY)


def resolve_policy(name_or_path: str | Path) -> Path:
    """A registered policy name or an existing file -> the file to load the contract from."""
    text = str(name_or_path)
    if text in REGISTRY:
        return POLICY_DIR / REGISTRY[text]
    path = Path(text)
    if path.is_file():
        return path
    if path.exists():
        check_regular_file(path)          # a FIFO or directory: says which, instead of "no such file"
    raise ContractError(
        f"policy '{text}': not a registered name ({', '.join(registered_names())}) and no such file")
