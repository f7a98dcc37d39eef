# Contract for the public holosoma G1 29-DoF walker (PyPI # Contract for the public holosomaholosota-inference 0.1.3).
# Its observation terms are concatenated in alphabeticalhis policy.
contract_version: 1
name: holosoma-g1-walk
robot: g1_29dof
onnx:
  file :G1 pkg:holosoma_inf 