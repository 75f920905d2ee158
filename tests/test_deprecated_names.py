"""Renamed public names keep working, with a DeprecationWarning (issue 14)."""

import subprocess
import sys
import textwrap


def run(code: str, *flags: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter, so that a module's first import is what runs."""
    return subprocess.run(
        [sys.executable, *flags, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )


def test_the_old_numpy_reference_name_gives_the_same_modules():
    done = run(
        """
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            import pmlrs.reference
            import pmlrs.reference.pml as old_pml
            from pmlrs.reference.lie import tracking_control
        import pmlrs.numpy_reference as new
        import pmlrs.numpy_reference.pml as new_pml
        assert old_pml is new_pml and tracking_control is new.lie.tracking_control
        assert pmlrs.reference.PmlModel is new.PmlModel and pmlrs.reference.simulation is new.simulation
        assert set(pmlrs.reference.__all__) == set(new.__all__)
        (warning,) = [w for w in caught if issubclass(w.category, DeprecationWarning)]
        assert "pmlrs.numpy_reference" in str(warning.message), warning.message
        """
    )
    assert done.returncode == 0, done.stderr


def test_only_the_old_name_warns():
    assert run("import pmlrs.numpy_reference, pmlrs.numpy_reference.pml", "-W", "error::DeprecationWarning").returncode == 0
    refused = run("import pmlrs.reference", "-W", "error::DeprecationWarning")
    assert refused.returncode != 0 and "pmlrs.reference is now pmlrs.numpy_reference" in refused.stderr
