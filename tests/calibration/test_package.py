"""The calibration package: every public name resolves, and convert's names come without pandas."""

from __future__ import annotations

import subprocess
import sys


def test_every_public_name_resolves() -> None:
    import postproc.calibration as calibration

    for name in calibration.__all__:
        assert getattr(calibration, name) is not None, name
    assert set(calibration.__all__) <= set(dir(calibration))


def test_convert_names_come_without_pandas_and_compensate_is_the_function() -> None:
    code = (
        "import sys, types\n"
        "import postproc.calibration.compensate\n"
        "from postproc.calibration import compensate, load_calibration\n"
        "from postproc import pipeline\n"
        "print(isinstance(compensate, types.FunctionType), 'pandas' in sys.modules)\n"
        "from postproc.calibration import read_measurements\n"
        "print('pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False", "True"]
