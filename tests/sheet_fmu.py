"""What the sheet rung's FMU tests share: the scene, and the FMU's inputs and outputs by name."""

from contractile.reduced.sheet_codegen import SHEET_OUTPUT_NAMES

SCENE = "circle-zones-a"
INPUTS = ["pressure", "x_lt_0_matrix_field", "x_lt_0_fiber_field", "x_gt_0_matrix_field", "x_gt_0_fiber_field"]
OUTPUTS = [*SHEET_OUTPUT_NAMES, "pullin_margin"]
