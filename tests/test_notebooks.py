"""Executes each notebook in notebooks/ end to end (fast mode, SRA_NOTEBOOK_FAST=1) with nbclient, in a temp dir.

The kernel is this interpreter (sys.executable: the venv's python), not whatever `python3` kernelspec Jupyter
finds first. The committed notebooks must carry no outputs.

Each kernel compiles its own programs: there is no persistent compilation cache in the tests (conftest.py says
why; `SRA_TEST_JAX_CACHE=1` turns one on, which the kernels inherit).
"""

import importlib.util
import json
import os
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.quick_compile  # its programs run briefly: compiled with XLA's optimisations off (conftest.py)

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from jupyter_client.kernelspec import KernelSpecManager  # noqa: E402  (a dependency of nbclient)
from jupyter_client.manager import KernelManager  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
CELL_TIMEOUT = 240  # seconds per cell: the slowest cells compile the trainer (~15-30 s on 2 CPU cores)


def _has_goals() -> bool:
    try:
        import sra.goals  # noqa: F401
    except Exception:
        return False
    return True


CASES = [
    pytest.param("quickstart.ipynb", id="quickstart"),
    pytest.param("critical_period.ipynb", id="critical_period"),
    pytest.param("sagg_exploration.ipynb", id="sagg_exploration", marks=pytest.mark.skipif(
        not _has_goals(), reason="sra.goals cannot be imported (the SAGG-RIAC sampler is not in this checkout)")),
]


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory):
    """A kernelspec that runs ipykernel on this very interpreter."""
    d = tmp_path_factory.mktemp("kernels")
    spec = d / "sra-test-python"
    spec.mkdir()
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "sra test kernel", "language": "python"}))
    return d


@pytest.mark.parametrize("name", CASES)
def test_notebook_runs(name, kernel_dir, tmp_path, monkeypatch):
    path = NOTEBOOKS / name
    book = nbformat.read(path, as_version=4)
    code = [c for c in book.cells if c.cell_type == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code), (
        f"{name} is committed with outputs; clear them (jupyter nbconvert --clear-output --inplace {path})")
    assert "SRA_NOTEBOOK_FAST" in "".join(c.source for c in code), f"{name} has no fast mode"

    # The kernel inherits this environment: fast mode, and the checkout importable even if not installed
    # (the install cell is skipped when `sra` is importable, so it never reaches for the network here).
    monkeypatch.setenv("SRA_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
    assert importlib.util.find_spec("sra") is not None

    km = KernelManager(kernel_name="sra-test-python",
                       kernel_spec_manager=KernelSpecManager(kernel_dirs=[str(kernel_dir)]))
    client = nbclient.NotebookClient(book, km=km, timeout=CELL_TIMEOUT, allow_errors=False,
                                     resources={"metadata": {"path": str(tmp_path)}})
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as e:
        pytest.fail(f"{name} failed in fast mode:\n{e}")
    finally:  # the kernel manager is ours, so is its kernel (left running it holds ~1.5 GB and its threads)
        if km.has_kernel:
            km.shutdown_kernel(now=True)
    errors = [o for c in book.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors, errors


def test_colab_install_cells_read_one_repository_url():
    """Every notebook's install cell defaults to the one URL of pyproject.toml ([project.urls] Repository)."""
    import re
    url = re.search(r'Repository = "([^"]+)"', (REPO / "pyproject.toml").read_text()).group(1)
    for name in CASES:
        first = nbformat.read(NOTEBOOKS / (name.values[0] if hasattr(name, "values") else name), as_version=4)
        install = next(c.source for c in first.cells if c.cell_type == "code")
        assert f'os.environ.get("SRA_REPO_URL", "{url}.git")' in install, name
        assert "YOUR-ORG" not in install
