"""console's last nets of issue 15: a NaN figure and a diverged training give one line, no traceback."""

import math

import numpy as np
import pytest
import typer

from graspkit import console


def test_emit_names_a_non_finite_figure(capsys):
    with pytest.raises(typer.Exit) as info:
        console.emit({"metrics": {"accuracy": 0.5, "iou": [1.0, float("nan")]}}, True)
    assert info.value.exit_code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "metrics.iou[1]" in err and "not a finite number" in err
    assert console._non_finite({"a": np.float32("inf")}) == "a" and console._non_finite({"a": [1, 2.0]}) is None
    console.emit({"ok": 1.0}, True)
    assert capsys.readouterr().out.strip().startswith("{")


def test_a_diverged_training_is_a_user_error(capsys):
    with pytest.raises(typer.Exit):
        with console.user_errors():
            raise FloatingPointError("loss became nan at epoch 2; lower the learning rate")
    assert "lower the learning rate" in capsys.readouterr().err


@pytest.mark.parametrize("value, ok", [(0.5, True), (1.0, False), (0.0, False), (math.nan, False), (None, True)])
def test_check_range_open_ends(value, ok):
    if ok:
        console.check_range(value, "--threshold", 0, 1, open_low=True, open_high=True)
    else:
        with pytest.raises(typer.Exit):
            console.check_range(value, "--threshold", 0, 1, open_low=True, open_high=True)
