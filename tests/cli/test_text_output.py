"""Tables and progress of every command come from one module (pidrobust._text, on rich)."""

import numpy as np

from pidrobust._text import format_table
from pidrobust.cli.analyze import _gamma_rows


def test_a_table_wraps_to_the_given_width_and_keeps_every_word():
    """With a width, long cells wrap so that every line fits; no word is lost; no width never wraps."""
    rows = [("name", "note"), ("ur5", " ".join(f"word{i}" for i in range(40)))]
    wrapped = format_table(rows, align="l", width=50)
    assert all(len(line) <= 50 for line in wrapped.splitlines()) and len(wrapped.splitlines()) > 2
    assert wrapped.split() == format_table(rows, align="l").split()
    assert len(format_table(rows, align="l").splitlines()) == 2


def test_cells_are_plain_text():
    """Brackets stay as written (no rich markup) and no colour code is emitted."""
    text = format_table([("max|e| [rad]", "[bold]x[/bold]"), ("1", "2")])
    assert "[rad]" in text and "[bold]x[/bold]" in text and "\x1b" not in text


def test_the_gamma_table_splits_per_joint_beyond_two_joints():
    """A 6-joint arm's gamma table has one row per gamma and joint, the paper arm's one row per gamma."""

    class Point:
        gamma, status, predicted_period_s = 0.05, "ok", 1e-3

        def __init__(self, nv):
            self.max_abs_error = self.l2 = self.peak_torque = self.rms_torque = np.arange(1.0, nv + 1)

    class Sweep:
        def __init__(self, nv, n):
            self.joint_names = tuple(f"j{i}" for i in range(nv))
            self.points = [Point(nv) for _ in range(n)]

    six = _gamma_rows(Sweep(6, 2))
    assert len(six) == 1 + 12 and six[0][2] == "joint" and [r[2] for r in six[1:7]] == [f"j{i}" for i in range(6)]
    assert max(len(line) for line in format_table(six).splitlines()) < 120
    two = _gamma_rows(Sweep(2, 2))
    assert len(two) == 3 and two[1][2] == "1,2"


def test_a_wide_numeric_table_splits_into_blocks_led_by_its_key_columns():
    """Past the width, columns go into blocks that each repeat the key columns; no number is cut."""
    header = ("joint", *(f"column {i} [N m]" for i in range(8)))
    rows = [header] + [(f"joint{j}", *(f"{1.2345e5 * (j + 1):.4g}" for _ in range(8))) for j in range(6)]
    text = format_table(rows, align="lr", width=70)
    blocks = text.split("\n\n")
    assert len(blocks) > 1 and all(len(line) <= 70 for line in text.splitlines())
    for block in blocks:
        assert [line.split()[0] for line in block.splitlines()] == ["joint"] + [f"joint{j}" for j in range(6)]
    assert text.count("1.234e+05") == 8  # joint0's numbers whole, once per column
    assert format_table(rows, align="lr") == format_table(rows, align="lr", width=10_000)


def test_the_design_table_fits_a_narrow_terminal(ur5):
    """The UR5 design table split for 80 columns keeps every joint's row in every block."""
    from pidrobust.control.design import design_robust_pid

    design = design_robust_pid(ur5, control_period=1e-4)
    text = design.table(width=80)
    assert all(len(line) <= 80 for line in text.splitlines()[1:])
    assert text.count("shoulder_pan_joint") >= 2 and "Kd [N m s/rad]" in text
